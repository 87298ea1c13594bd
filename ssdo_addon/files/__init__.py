"""Reading passes and writing layers: EXR, display PNGs, paths written whole, provenance."""

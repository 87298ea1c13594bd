"""The settings a user declares, checked once: kernel settings, the options table's types, frame ranges."""

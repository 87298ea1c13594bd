"""The engine's commands: `python -m ssdo_addon` (cli), its requirement check, the extension build."""

"""Write the settings declared in ssdo_addon/options.py into farm/ssdo.openjd.yaml: one job
parameter each (named as the setting, in CamelCase; empty keeps the scene's panel setting) and
the line that passes it to `render`, between the template's BEGIN/END markers.

    python farm/declared_settings.py          # rewrite the template (tests/test_options.py checks it is current)
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ssdo_addon.options import OPTIONS  # noqa: E402

TEMPLATE = ROOT / "farm" / "ssdo.openjd.yaml"
BEGIN, END = "# BEGIN declared settings (farm/declared_settings.py)", "# END declared settings"


def farm_options():
    return [option for option in OPTIONS if "farm" in option.surfaces]


def parameters(indent: str = "  ") -> list[str]:
    lines = []
    for option in farm_options():
        allowed = [""] + (["true", "false"] if option.kind == "bool" else list(option.values))
        lines += [f"{indent}- name: {option.farm_name}", f"{indent}  type: STRING", f'{indent}  default: ""']
        if len(allowed) > 1:
            lines.append(f"{indent}  allowedValues: {json.dumps(allowed)}")
        lines.append(f"{indent}  description: {json.dumps(option.help + '; empty keeps the scene setting.')}")
    return lines


def script_lines(indent: str) -> list[str]:
    lines = []
    for option in farm_options():
        value = f"{{{{Param.{option.farm_name}}}}}"
        if option.kind == "bool":
            lines.append(f'{indent}[ "{value}" = "true" ] && args+=({option.flag})')
            lines.append(f'{indent}[ "{value}" = "false" ] && args+=(--no-{option.flag[2:]})')
        else:
            lines.append(f'{indent}[ -n "{value}" ] && args+=({option.flag} "{value}")')
    return lines


def rewritten(text: str) -> str:
    """The template with each BEGIN/END block made anew (the first in the parameters, the second in
    the Run script), keeping each marker's indentation."""
    out, lines, index, block = [], text.split("\n"), 0, 0
    while index < len(lines):
        line = lines[index]
        out.append(line)
        if line.strip() == BEGIN:
            indent = line[:len(line) - len(line.lstrip())]
            out += parameters(indent) if block == 0 else script_lines(indent)
            block += 1
            while lines[index].strip() != END:
                index += 1
            out.append(lines[index])
        index += 1
    return "\n".join(out)


if __name__ == "__main__":
    TEMPLATE.write_text(rewritten(TEMPLATE.read_text()))

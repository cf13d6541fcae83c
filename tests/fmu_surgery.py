"""Make broken copies of a good FMU: edit its modelDescription.xml or drop files (test helper)."""
from __future__ import annotations

import zipfile
from pathlib import Path


def altered(src: Path, dest: Path, edit=lambda xml: xml, drop=lambda name: False) -> Path:
    """Copy ``src`` to ``dest`` with ``edit`` applied to the XML text and ``drop``-ped members."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if drop(item.filename):
                continue
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = edit(data.decode()).encode()
            zout.writestr(item, data)
    return dest


def remove_variable(xml: str, name: str) -> str:
    """Delete one ScalarVariable and its ModelStructure entries, renumbering the later ones."""
    import re

    start = xml.index(f'name="{name}"')
    open_at = xml.rindex("<ScalarVariable", 0, start)
    close_at = xml.index("</ScalarVariable>", start) + len("</ScalarVariable>")
    position = xml.count("<ScalarVariable", 0, open_at) + 1  # 1-based index of the variable
    xml = xml[:open_at] + xml[close_at:]
    xml = re.sub(rf'\s*<Unknown index="{position}"[^>]*/>', "", xml)
    return re.sub(r'<Unknown index="(\d+)"',
                  lambda m: f'<Unknown index="{int(m[1]) - (int(m[1]) > position)}"', xml)

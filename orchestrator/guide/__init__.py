"""Short user guides shipped inside the package (``drifters guide [TOPIC]`` prints one), so error
messages can point to text every installation has; the full documentation is the repository's
``docs/``."""
from __future__ import annotations

from importlib import resources


def topics() -> list[str]:
    return sorted(p.name[:-3] for p in resources.files(__name__).iterdir()
                  if p.name.endswith(".md"))


def text(topic: str) -> str:
    """The guide ``topic`` (see ``topics()``); KeyError if there is none."""
    if topic not in topics():
        raise KeyError(topic)
    return resources.files(__name__).joinpath(f"{topic}.md").read_text()

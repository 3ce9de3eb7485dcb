"""The TOML files shipped inside a package's ``data/`` folder: the bundled scenarios and campaigns.

One listing and one reader serve both (``mtlmilp show NAME``, ``load_scenario("phi1")``, ``mtlmilp sweep
rhc_random_worlds``); each caller names its kind and its own error type.
"""

from __future__ import annotations

from importlib import resources
from importlib.abc import Traversable

__all__ = ["bundled_dir", "bundled_names", "bundled_text"]


def bundled_dir(package: str) -> Traversable:
    """The ``data/`` folder of ``package`` (``"mtlmilp.scenarios"``, ``"mtlmilp.campaign"``)."""
    return resources.files(package).joinpath("data")


def bundled_names(package: str) -> list[str]:
    """The names of the TOML files in ``package``'s ``data/`` folder, sorted, without ``.toml``."""
    return sorted(p.name[:-5] for p in bundled_dir(package).iterdir() if p.name.endswith(".toml"))


def bundled_text(package: str, name: str, kind: str, error: type[Exception]) -> str:
    """The text of the bundled ``kind`` ``name``; ``error`` naming the bundled ones if there is none."""
    names = bundled_names(package)
    if name not in names:
        raise error(f"no bundled {kind} is called {name!r}; bundled: {', '.join(names) or 'none'}")
    return bundled_dir(package).joinpath(f"{name}.toml").read_text(encoding="utf-8")

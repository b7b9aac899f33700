"""Reading a YAML file safely (``yaml.safe_load``: no object construction),
with the failure as the caller's typed error."""
from __future__ import annotations

from pathlib import Path

__all__ = ["read_yaml"]


def read_yaml(path, error: type, label: str):
    """The document of the YAML file ``path``; an unreadable file or invalid
    YAML raises ``error`` (a :class:`~prr_dyn.errors.PrrDynError` subclass)
    as "<label>: cannot be read (…)" or "<label>: not valid YAML: …"."""
    import yaml

    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise error(f"{label}: cannot be read ({exc.strerror or exc})") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise error(f"{label}: not valid YAML: {str(exc).splitlines()[0]}") from None

"""``python -m sklearn_mls`` runs the command line."""

from ._cli import main

if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

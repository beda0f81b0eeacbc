"""``python -m sklearn_mls`` runs the command line."""

from ._cli import run

if __name__ == "__main__":  # pragma: no cover
    run()

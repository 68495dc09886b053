"""`python -m auv3d` runs the command-line interface."""

from auv3d.cli import main

if __name__ == "__main__":
    raise SystemExit(main())

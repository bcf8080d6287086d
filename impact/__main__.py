"""``python -m impact``: the same application as the ``impact`` command."""
from impact.cli.app import main

if __name__ == "__main__":
    main()

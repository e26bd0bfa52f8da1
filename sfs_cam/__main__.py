import sys

from .cli import main

if __name__ == "__main__":  # not when a worker process (the console's job checker) imports it again
    sys.exit(main())

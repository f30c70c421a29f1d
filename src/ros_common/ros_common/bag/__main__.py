"""``python -m ros_common.bag info BAG``, ``check BAG`` and ``recover BAG OUT``."""

import sys

from ros_common.bag.cli import main

if __name__ == '__main__':
    sys.exit(main())

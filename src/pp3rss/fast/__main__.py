"""``python -m pp3rss.fast``: compile the batch kernels ahead of time (:mod:`pp3rss.fast.aot`)."""
import sys

from .aot import main

sys.exit(main())

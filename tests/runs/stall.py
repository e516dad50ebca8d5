"""Run under torchrun by test_distributed_timeout.py: rank 1 hangs before a collective operation."""

import time

from drive.runs import distributed

here = distributed.init_from_env("cpu")
with distributed.stop_on_timeout(grace=3.0):
    if here.rank == 1:
        time.sleep(120)  # hung: torchrun ends it once rank 0 has given up
    distributed.all_sum([1.0])
distributed.shutdown()

"""Loaded by the test cluster's Dask workers (``dask worker --preload``), never by stepcli.

It gives the tests in test_batch_cluster.py two kinds of job they cannot get
from real clips: a job whose output is named ``crash*`` kills its worker
process (after noting the attempt in the file ``$STEPCLI_TEST_ATTEMPTS``),
and one named ``slow*`` takes 0.2 s longer, so a batch of them lasts long
enough to lose a worker or be interrupted half way.
"""

import os
import time

from stepcli import batch

SLOW_S = 0.2

if not hasattr(batch, "untested_run_job"):  # a worker may load its preloads more than once
    batch.untested_run_job = batch.run_job

    def run_job(job):
        name = os.path.basename(job.output)
        if name.startswith("crash"):
            with open(os.environ["STEPCLI_TEST_ATTEMPTS"], "a") as f:
                f.write(f"{name}\n")
            os._exit(3)
        if name.startswith("slow"):
            time.sleep(SLOW_S)
        return batch.untested_run_job(job)

    batch.run_job = run_job

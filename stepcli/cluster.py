"""Batch jobs on a Dask cluster (``dask.distributed``): the engine of ``stepcli batch --scheduler``.

This process is the Dask client: it connects to a running scheduler (only
the one it is given), sends each job as one task, and writes the manifest
as results come back. A task runs :func:`stepcli.batch.run_job` on a
worker, which reads the inputs and writes the outputs itself, by path, on a
filesystem every machine sees at the same paths, through the same atomic
writes as a local batch, so the outputs are the same bytes. A worker keeps
the clips, bodies and step databases it has read for the rest of the batch
(the caches of :mod:`stepcli.batch`) and forgets them when another batch
reaches it, since a file may have changed in between.

A worker that dies (killed, lost, out of memory) takes its running job
with it; the scheduler runs the job again on another worker, up to its
``distributed.scheduler.allowed-failures`` times (Dask's default is 3; 1
gives "retried once"), and then the job fails with KilledWorker, which
becomes its error line here. Dask's ``retries`` is not used: it re-runs a
task that raised, and a job's errors are its own result (the same on every
try), not raised.

``dask`` and ``distributed`` are the optional ``cluster`` extra, imported
only here, only when a scheduler is given.
"""

import asyncio
import dataclasses
import logging
import os
import secrets
import socket

from . import __version__, api, batch
from .errors import StepcliError, UsageError, quoted

INSTALL_HINT = "pip install 'stepcli[cluster]'"
CONNECT_TIMEOUT_S = 10.0  # to reach the scheduler, and then for it to have a worker
CLOSE_TIMEOUT_S = 5.0
SCHEMES = ("tcp", "tls")


def _distributed():
    try:
        import distributed
    except ImportError:
        raise UsageError(f"--scheduler needs Dask, the cluster extra: {INSTALL_HINT}") from None
    return distributed


def checked_address(address: str) -> str:
    """``address`` if it names a scheduler (``tcp://HOST:PORT``, ``tls://...``, or ``HOST:PORT``);
    UsageError otherwise."""
    from distributed.comm.addressing import parse_address, parse_host_port

    expected = f"scheduler address {quoted(address)}: expected tcp://HOST:PORT (--scheduler or STEPCLI_SCHEDULER)"
    try:
        scheme, location = parse_address(address)
        host, port = parse_host_port(location)
    except (ValueError, TypeError):
        raise UsageError(expected) from None
    if scheme not in SCHEMES or not host or not 0 < port < 65536:
        raise UsageError(expected)
    return address


class Cluster:
    """The Dask engine: connected to the scheduler at ``address`` on creation (StepcliError, exit
    1, within :data:`CONNECT_TIMEOUT_S` when it cannot be reached or has no worker), closed on exit."""

    def __init__(self, address: str):
        distributed = _distributed()
        import dask.config  # installed with distributed

        self.address = checked_address(address)
        self.futures = {}  # future -> job, while it has not ended
        # Bounded waits for every connection (to fetch a result from a worker that has just died,
        # too), and Dask's log lines kept off stderr, where every line is stepcli's (STEPCLI_DEBUG=1
        # shows them).
        self.config = dask.config.set({"distributed.comm.timeouts.connect": f"{CONNECT_TIMEOUT_S}s"})
        names = ["distributed"] + [n for n in logging.root.manager.loggerDict if n.startswith("distributed.")]
        self.log_levels = {} if os.environ.get("STEPCLI_DEBUG") else {n: logging.getLogger(n).level for n in names}
        for name in self.log_levels:
            logging.getLogger(name).setLevel(logging.CRITICAL)
        self.client = None
        try:
            probe(self.address, distributed)
            self.client = distributed.Client(self.address, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
            self._check_workers()
        except BaseException as e:
            self.close()
            if isinstance(e, OSError):  # refused, timed out, no such host
                raise StepcliError(f"{self.address}: cannot reach the Dask scheduler: {e}") from None
            raise

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def _check_workers(self) -> None:
        """StepcliError unless the scheduler has a worker that runs this version of stepcli."""
        try:
            self.client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
        except TimeoutError:
            raise StepcliError(f"{self.address}: the Dask scheduler has no workers "
                               f"(start some: dask worker {self.address})") from None
        try:
            versions = self.client.run(_worker_version)
        except Exception as e:  # noqa: BLE001 -- whatever a worker raised, as one line
            raise StepcliError(f"{self.address}: a Dask worker cannot run stepcli ({type(e).__name__}: {e}); "
                               f"install {INSTALL_HINT.removeprefix('pip install ')} on every worker") from None
        for worker, version in sorted(versions.items()):
            if version != __version__:
                raise StepcliError(f"{self.address}: the Dask worker {worker} runs stepcli {version}, this is "
                                   f"{__version__}: install the same version everywhere (outputs would differ)")

    def run(self, jobs: list, done) -> None:
        """Run ``jobs`` on the cluster, calling ``done(outcome)`` in this thread as each one ends."""
        distributed = _distributed()
        batch_id = secrets.token_hex(8)
        bundled = api.default_database()
        self.futures = dict(zip(self.client.map(_run_on_worker, [_portable(job, bundled) for job in jobs],
                                                batch_id=batch_id, pure=False,
                                                key=[f"stepcli-batch-{batch_id}-{job.number}" for job in jobs]),
                                jobs))
        for future in distributed.as_completed(list(self.futures), loop=self.client.loop):
            job = self.futures.pop(future)
            done(self._outcome(future, job, distributed))
            future.release()  # the scheduler forgets it: a worker lost later does not run it again

    def _outcome(self, future, job, distributed) -> batch.Outcome:
        from distributed.utils import CancelledError

        try:
            return future.result()
        except distributed.KilledWorker as e:
            return batch.Outcome(job.number, error=f"its worker died while running it, on each of the "
                                                   f"{e.allowed_failures + 1} workers that tried it (a crash, or "
                                                   f"lost workers: see their logs)")
        except CancelledError as e:
            raise StepcliError(f"{self.address}: lost the Dask scheduler ({getattr(e, 'reason', e)}): the jobs "
                               f"not finished did not run (--resume runs them)") from None
        except Exception as e:  # noqa: BLE001 -- the task itself could not run (stepcli.batch.run_job catches the job's own)
            return batch.Outcome(job.number, error=f"the Dask worker could not run it: {type(e).__name__}: {e}")

    def stop(self) -> None:
        """Cancel the jobs that have not ended. A job already running on a worker runs to its end
        there (Dask cannot stop a running task): its outputs appear whole, or not at all."""
        if self.futures:
            self.client.cancel(list(self.futures))
            self.futures = {}

    def close(self) -> None:
        if self.client is not None:
            try:
                self.client.close(timeout=CLOSE_TIMEOUT_S)
            except Exception:  # noqa: BLE001 -- the scheduler is gone already: nothing left to close
                pass
        self.config.__exit__(None, None, None)
        for name, level in self.log_levels.items():
            logging.getLogger(name).setLevel(level)


def probe(address: str, distributed) -> None:
    """StepcliError (exit 1) unless a Dask scheduler answers at ``address`` within CONNECT_TIMEOUT_S.

    Dask's Client trusts what it connects to: a listener that never answers (an HTTP server, a
    silent port) held it for minutes, and a server sending other bytes made it fail deep inside
    (its clean-up then printing a traceback of its own). So first one bounded exchange of Dask's
    protocol, its handshake and ``identity`` request, with the TLS settings of Dask's
    configuration; the answer must be a scheduler's.
    """
    from distributed.comm import connect
    from distributed.comm.addressing import parse_address, parse_host_port

    async def identity():
        comm = await connect(address, timeout=CONNECT_TIMEOUT_S,
                             **distributed.Security().get_connection_args("client"))
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    try:
        reply = asyncio.run(asyncio.wait_for(identity(), CONNECT_TIMEOUT_S))
    except TimeoutError:
        try:  # something listens there, or nothing answers at all?
            socket.create_connection(parse_host_port(parse_address(address)[1]), timeout=1.0).close()
        except OSError:
            raise StepcliError(f"{address}: cannot reach the Dask scheduler: no connection within "
                               f"{CONNECT_TIMEOUT_S:g} s") from None
        raise StepcliError(f"{address}: not a Dask scheduler: it takes connections but gave no Dask answer "
                           f"within {CONNECT_TIMEOUT_S:g} s") from None
    except TypeError as e:  # distributed's word for a tls:// address without TLS settings
        raise StepcliError(f"{address}: cannot connect: {e} (Dask's distributed.comm.tls settings)") from None
    except OSError as e:  # refused, no such host, closed: Dask words each
        raise StepcliError(f"{address}: cannot reach the Dask scheduler: {e}") from None
    except Exception as e:  # noqa: BLE001 -- whatever other bytes make Dask's decoding raise
        raise StepcliError(f"{address}: not a Dask scheduler: its answer is not Dask's protocol "
                           f"({type(e).__name__}: {quoted(e)})") from None
    kind = reply.get("type") if isinstance(reply, dict) else None
    if kind != "Scheduler":
        raise StepcliError(f"{address}: not a Dask scheduler: it answers as {quoted(kind or type(reply).__name__)}"
                           + (" (give the scheduler's address, not a worker's)" if kind in ("Worker", "Nanny")
                              else ""))


def _with_db(job, db):
    return dataclasses.replace(job, options=tuple((k, db if k == "db" else v) for k, v in job.options))


def _portable(job, bundled):
    """The job as sent to a worker: relative paths relative to this process's working folder
    (a worker has its own; the reports still record them as given), the bundled step database
    (at ``bundled`` here) named, not located (a worker finds its own installed copy)."""
    job = dataclasses.replace(job, folder=os.getcwd())
    return _with_db(job, api.BUNDLED) if bundled is not None and dict(job.options).get("db") == bundled else job


_worker = {"batch": None}  # the batch this worker process last ran a job of


def _run_on_worker(job, batch_id: str) -> batch.Outcome:
    """One job, on a Dask worker."""
    if _worker["batch"] != batch_id:
        batch.clear_cache()  # a clip or database may have changed since another batch read it
        _worker["batch"] = batch_id
    if dict(job.options).get("db") == api.BUNDLED:
        job = _with_db(job, api.default_database())
    return batch.run_job(job)


def _worker_version() -> str:
    return __version__

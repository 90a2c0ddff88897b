"""Draw a report's figures to PNG bytes, in two processes where two cores are free.

A figure costs the report far more than its statistics (matplotlib lays out
and rasterizes every tick label, legend and annotation), and the figures are
independent of each other.  :func:`render` draws a list of figure jobs
(callables returning a :class:`matplotlib.figure.Figure`):

* ``workers = 1``: one after the other, in this process;
* ``workers = 2`` (the default where the process may run on two or more
  cores): this process and one child forked from it take the jobs from a
  shared counter, largest first.  The child inherits the imported modules and
  the dataset (nothing is pickled but the PNG bytes it sends back), so the
  process start costs a fork (milliseconds), not an interpreter start and
  matplotlib's import (a second or more).

The bytes do not depend on which process drew a figure (same code, same
state, same fonts): the report is identical with any number of workers.  A
job that raises gives its traceback instead of bytes; a child that dies or
stops answering leaves its unfinished jobs to this process.  Fork is used
only where the OS provides it (Linux, macOS); elsewhere the figures are drawn
serially.

``MC_REPORT_JOBS=1`` in the environment (or ``workers=1``) draws serially.

A job known early and independent of the rest of the report (the trajectory bundle, which reads a
few hundred files) can start at once in a child of its own, :class:`Early`, while this process
goes on computing the report's statistics (one core is otherwise idle then); its bytes are
collected when the figures are drawn, the same bytes as if it were drawn here.
"""
from __future__ import annotations

import io
import os
import sys
import traceback
import warnings

#: PNG resolution of every report figure (the report page is 1250 px wide at most; figures are 8-16 in)
DPI = 100
#: matplotlib settings of the report's figures: glyphs not hinted (FreeType's auto-hinter is a large part of
#: drawing a text, docs/performance.md; at 100 dpi and 7-11 pt the difference is a fraction of a pixel in the
#: letters' spacing)
RC = {"text.hinting": "no_hinting"}
#: how long the parent waits for the child's next figure before drawing the rest itself (s)
CHILD_TIMEOUT_S = 300.0
_PARENT = [0]  # the pid that forks the child (it dies with it)


def default_workers():
    """2 where this process may use two or more cores and fork exists; 1 otherwise (or ``MC_REPORT_JOBS``).

    1 inside a Jupyter kernel (its messaging threads make forking it a poor idea; ``workers=2`` still forks).
    """
    env = os.environ.get("MC_REPORT_JOBS", "").strip()
    if env:
        try:
            return max(1, int(env))
        except ValueError:
            return 1
    if not hasattr(os, "fork") or "ipykernel" in sys.modules:  # a notebook kernel's threads are not forked
        return 1
    try:
        ncpu = len(os.sched_getaffinity(0))
    except AttributeError:  # macOS
        ncpu = os.cpu_count() or 1
    return 2 if ncpu >= 2 else 1


def draw(job):
    """``(png_bytes, None)`` or ``(None, traceback text)`` for one job (a callable returning a Figure)."""
    import matplotlib
    import matplotlib.pyplot as plt

    fig = None
    try:
        with matplotlib.rc_context(RC):
            fig = job()
            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=DPI, pil_kwargs={"compress_level": 3})
        return buf.getvalue(), None
    except Exception:
        return None, traceback.format_exc()
    finally:
        if fig is not None:
            plt.close(fig)


def render(jobs, weights=None, workers=None):
    """Draw every job; return a list of ``(png_bytes or None, error text or None)`` in the jobs' order.

    Parameters
    ----------
    jobs : list of callables returning a Figure
    weights : list of float, optional
        Relative cost of each job (e.g. its number of panels): the largest are
        started first so that the two processes finish together.
    workers : int, optional
        1 or 2 (default :func:`default_workers`).
    """
    n = len(jobs)
    workers = default_workers() if workers is None else max(1, int(workers))
    if workers < 2 or n < 2 or not hasattr(os, "fork"):
        return [draw(j) for j in jobs]
    order = sorted(range(n), key=lambda i: -(weights[i] if weights else 1.0))
    return _render_two(jobs, order)


def _render_two(jobs, order):
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    _PARENT[0] = os.getpid()
    counter = ctx.Value("i", 0)
    recv, send = ctx.Pipe(duplex=False)

    def take():
        with counter.get_lock():
            k = counter.value
            counter.value = k + 1
        return order[k] if k < len(order) else None

    def child():
        _child_setup()  # Ctrl-C is the parent's to handle; the child dies with it
        try:
            while (i := take()) is not None:
                send.send((i,) + draw(jobs[i]))
        finally:
            send.send(None)
            send.close()

    results = {}
    with warnings.catch_warnings():
        # Python >= 3.12 warns that forking a multi-threaded process (Arrow's and BLAS's idle pools) may deadlock
        # the child; the child only draws with matplotlib and numpy, and its work falls back to this process if
        # it stops answering (CHILD_TIMEOUT_S).
        warnings.simplefilter("ignore", DeprecationWarning)
        proc = ctx.Process(target=child, daemon=True)
        import signal

        # SIGINT blocked over the fork: the child ignores it before it can arrive (a terminal's Ctrl-C
        # goes to the whole process group, and the child must not print a KeyboardInterrupt of its own)
        blocked = hasattr(signal, "pthread_sigmask")
        if blocked:
            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            proc.start()
        except OSError:  # no fork (memory, limits): draw here
            if blocked:
                signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
            return [draw(j) for j in jobs]
    try:
        if blocked:  # a Ctrl-C held over the fork is raised here, and the child is stopped below
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
        send.close()
        while (i := take()) is not None:
            results[i] = draw(jobs[i])
        try:
            while True:
                if not recv.poll(CHILD_TIMEOUT_S):
                    break
                msg = recv.recv()
                if msg is None:
                    break
                results[msg[0]] = (msg[1], msg[2])
        except (EOFError, OSError):  # the child died: what it did not send is drawn below
            pass
        recv.close()
        proc.join(5)
    finally:  # also on Ctrl-C: the child goes with this process
        if proc.is_alive():
            proc.terminate()
            proc.join()
    return [results[i] if i in results else draw(jobs[i]) for i in range(len(jobs))]


def _child_setup():
    """In the forked child: ignore SIGINT (then unblock it), and die with the parent (Linux)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
        if os.getppid() != _PARENT[0]:  # the parent died before the prctl
            os._exit(1)


class Early:
    """A figure job started now in a forked child (where two processes may draw), its result collected later.

    Parameters
    ----------
    job : callable returning a Figure
    workers : int, optional
        1: nothing is forked, :meth:`result` draws the job here; default :func:`default_workers`.

    :meth:`result` gives ``(png_bytes or None, error text or None)`` as :func:`draw` does; a child
    that dies or stops answering (:data:`CHILD_TIMEOUT_S`) leaves the job to this process.
    """

    def __init__(self, job, workers=None):
        self.job = job
        self.proc = self.recv = None
        workers = default_workers() if workers is None else max(1, int(workers))
        if workers < 2 or not hasattr(os, "fork"):
            return
        import multiprocessing as mp

        ctx = mp.get_context("fork")
        recv, send = ctx.Pipe(duplex=False)

        def child():
            _child_setup()  # Ctrl-C is the parent's to handle; the child dies with it
            try:
                send.send(draw(job))
            finally:
                send.close()

        import signal

        _PARENT[0] = os.getpid()
        blocked = hasattr(signal, "pthread_sigmask")  # SIGINT blocked over the fork, as in _render_two
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)  # as in _render_two
            proc = ctx.Process(target=child, daemon=True)
            if blocked:
                signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
            try:
                proc.start()
            except OSError:  # no fork: drawn here when asked
                recv.close()
                send.close()
                return
            finally:
                if blocked:  # a Ctrl-C held over the fork is raised here (the daemonic child goes at exit)
                    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
        send.close()
        self.proc, self.recv = proc, recv

    def result(self):
        """The job's ``(png_bytes, error)``: the child's, or drawn here if there is no child or it failed."""
        if self.proc is None:
            return draw(self.job)
        out = None
        try:
            if self.recv.poll(CHILD_TIMEOUT_S):
                out = self.recv.recv()
        except (EOFError, OSError):  # the child died before sending
            out = None
        self.recv.close()
        self.proc.join(5)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join()
        self.proc = None
        return out if out is not None else draw(self.job)

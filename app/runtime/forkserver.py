"""The fork server every loop process starts from (:mod:`app.runtime.process`).

A ``spawn`` child starts a new interpreter and imports numpy, scipy, numba, the plant and the
core again (2.4 s of CPU each here). Multiprocessing's fork server is such an interpreter,
started once, that has imported :data:`PRELOAD`; each loop process is forked from it, so it
shares nothing with the web side (no threads, sockets or event loop of the web process) and
starts with those modules loaded. :func:`start` starts the server early (the console's first
step), so that its imports run on another core while the web side imports its own.

The server is started with the environment of that moment: its children inherit that
environment, not the caller's later one (what a child needs comes in its picklable recipe).
"""

from __future__ import annotations

import multiprocessing as mp
from multiprocessing import forkserver
from multiprocessing.context import ForkServerContext

PRELOAD = ["app.runtime.factory"]  # the plant, the drivers' factories, the core


def context() -> ForkServerContext:
    """The forkserver context with :data:`PRELOAD` set (before the server starts)."""
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(PRELOAD)
    return ctx


def start() -> None:
    """Start the fork server now, if it is not running; returns without waiting for its
    imports."""
    context()
    forkserver.ensure_running()

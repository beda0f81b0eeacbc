"""Ordered, bounded maps: in this process or on a dask cluster.

The out-of-core scene path hands its independent pieces of work (a bucket's
components, a ground tile, a batch of segments to classify) to a *mapper*:
``mapper(func, items, *shared)`` yields ``func(item, *shared)`` for every
item, **in the order of** ``items``, so the results are assembled exactly as
one process would assemble them. :func:`local_map` runs them here;
:func:`dask_map` submits them to a ``dask.distributed`` client, with the
``shared`` arguments sent to the workers once and at most ``window`` tasks in
flight (the results of a city-scale scan never pile up on the client).

Nothing here imports dask: a dask mapper is built from a client the caller
made, and :func:`make_mapper` imports ``dask.distributed`` only when given a
scheduler address.
"""

from __future__ import annotations

from collections import deque

__all__ = ["local_map", "dask_map", "make_mapper"]


def local_map(func, items, *shared):
    """``func(item, *shared)`` for each item, in order, in this process."""
    for item in items:
        yield func(item, *shared)


def dask_map(client, window=None):
    """A mapper that runs the tasks on the workers of ``client``.

    Parameters
    ----------
    client : dask.distributed.Client
    window : int, default=None
        Tasks in flight at a time (results are yielded in order, so at most
        this many results wait on the client); ``None``: twice the workers'
        threads, at least 2.

    Returns
    -------
    mapper : callable
        ``mapper(func, items, *shared)``, an iterator of the results in the
        order of ``items``; ``shared`` arguments are scattered to every
        worker once per call.
    """

    def mapper(func, items, *shared):
        size = window
        if size is None:
            size = max(2, 2 * sum(client.nthreads().values()))
        # one future per argument (a list given alone would be scattered
        # element by element)
        futures = client.scatter(list(shared), broadcast=True, hash=False)
        pending = deque()
        try:
            for item in items:
                pending.append(client.submit(func, item, *futures, pure=False))
                if len(pending) >= size:
                    yield pending.popleft().result()
            while pending:
                yield pending.popleft().result()
        finally:
            for f in pending:
                f.cancel()
            for f in futures:
                f.release()

    return mapper


def make_mapper(scheduler=None, client=None):
    """The mapper for a scheduler address, a client, or neither (local).

    Parameters
    ----------
    scheduler : str, default=None
        Address of a running ``dask.distributed`` scheduler
        (``"tcp://host:8786"``); a client is opened to it. Needs the
        ``dask[distributed]`` extra.
    client : dask.distributed.Client, default=None
        An open client (its cluster is used as it is).

    Returns
    -------
    mapper : callable
    close : callable
        Closes the client opened for ``scheduler`` (nothing otherwise).
    """
    if scheduler is not None and client is not None:
        raise ValueError("give scheduler or client, not both.")
    if client is not None:
        return dask_map(client), lambda: None
    if scheduler is None:
        return local_map, lambda: None
    try:
        from dask.distributed import Client
    except ImportError as exc:
        raise ImportError(
            f"scheduler={scheduler!r} needs dask.distributed: pip install "
            "'sklearn-mls[dask]'"
        ) from exc
    opened = Client(scheduler)
    return dask_map(opened), opened.close

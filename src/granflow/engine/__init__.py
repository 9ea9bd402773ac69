"""The compiled event-driven core: prediction (roots), queue (tournament tree), loop (events).

Nothing here is public API: :class:`granflow.Simulation` drives it.
"""

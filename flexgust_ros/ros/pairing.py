"""Pairing per-step messages of several topics by their stamp (plain Python, no ROS).

The simulator stamps every per-step message of step k with t_k (docs/ros-interface.md#step-order),
but the topics of one step reach a subscriber in no guaranteed order: tried from an independent
client, one run in four saw a step's ``odom`` before that step's ``wing/loads``.  A controller that
acts on step k must therefore use the messages stamped t_k of every topic it reads, never the
latest of each.  :class:`StampPairing` holds the recent messages of each stream until the other
streams' messages of the same stamp arrive, hands out the complete set once, and counts the
messages it had to drop without a partner.

Each stream is assumed in order (one publisher per topic: a DDS reader delivers a writer's samples
in order, dropping, never reordering, under best effort); a stamp lower than the stream's previous
one is a restart of the simulation (``reset``/``retrim``: time back to 0), which starts a new
*generation*: the first stream to see a restart opens it, the others join it when they see theirs.
Messages pair only within the same generation, so a message from before a restart never pairs with
one from after it, whatever the order in which the streams see the restart.  (Two restarts within
the delivery delay, of which a stream saw one only, are taken as the later one.)
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Pair:
    """The messages of every stream stamped ``t_ns``.

    Attributes
    ----------
    t_ns : int
    values : dict
        {stream: the value given with its message}.
    restarted : bool
        The first pair after a restart of the simulation (time went back).
    """

    t_ns: int
    values: dict
    restarted: bool


class StampPairing:
    """Pairs the messages of ``streams`` by stamp.

    Parameters
    ----------
    streams : sequence of str
        Names of the streams (e.g. ``('odom', 'loads')``).
    keep : int
        Messages held per stream while they wait for their partners; beyond that the oldest is
        dropped (and counted as unpaired).

    Attributes
    ----------
    paired : int
        Complete sets handed out.
    unpaired : dict
        {stream: messages dropped without the other streams' messages of the same stamp}.
    duplicates : dict
        {stream: messages whose stamp repeated the stream's previous one (ignored)}.
    """

    def __init__(self, streams, keep=16):
        self.streams = tuple(streams)
        if len(self.streams) < 2 or len(set(self.streams)) != len(self.streams):
            raise ValueError(f'streams {streams!r}: expected two or more distinct names')
        self.keep = int(keep)
        self.paired = 0
        self.unpaired = {s: 0 for s in self.streams}
        self.duplicates = {s: 0 for s in self.streams}
        self._gen = {s: 0 for s in self.streams}
        self._last = {s: None for s in self.streams}
        self._held = {s: {} for s in self.streams}  # {(generation, t_ns): value}
        self._paired_key = None

    def add(self, stream, t_ns, value=None):
        """A message of ``stream`` stamped ``t_ns`` [ns] carrying ``value``; returns the
        :class:`Pair` of ``t_ns`` when it completes one, else None."""
        t_ns = int(t_ns)
        last = self._last[stream]
        if last is not None and t_ns == last:
            self.duplicates[stream] += 1
            return None
        if last is not None and t_ns < last:
            # time went back: a restart, opened by this stream or already seen by another
            newest = max(self._gen.values())
            self._gen[stream] = newest if self._gen[stream] < newest else newest + 1
        self._last[stream] = t_ns
        key = (self._gen[stream], t_ns)
        others = [s for s in self.streams if s != stream]
        if all(key in self._held[s] for s in others):
            values = {s: self._held[s].pop(key) for s in others}
            values[stream] = value
            self._drop_older(key)
            restarted = self._paired_key is not None and key[0] > self._paired_key[0]
            self._paired_key = key
            self.paired += 1
            return Pair(t_ns, values, restarted)
        held = self._held[stream]
        held[key] = value
        if len(held) > self.keep:
            del held[min(held)]
            self.unpaired[stream] += 1
        return None

    def _drop_older(self, key):
        """Drop every held message older than the pair ``key``: its partners will not come (each
        stream is in order), so none of them can pair any more."""
        for s in self.streams:
            held = self._held[s]
            old = [k for k in held if k < key]
            for k in old:
                del held[k]
            self.unpaired[s] += len(old)

    @property
    def n_unpaired(self):
        return sum(self.unpaired.values())

    def text(self):
        """``paired 120, unpaired odom 1 loads 0``: the counts since the start."""
        return f'paired {self.paired}, unpaired ' + ' '.join(f'{s} {n}' for s, n in self.unpaired.items())

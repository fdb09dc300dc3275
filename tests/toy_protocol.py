"""A third protocol, defined outside the package, to show that a protocol is one class and one registry line.

"one-a-tick": the net protocol's person, but the loop lets the robot make one move per tick and the tables
give the sample sd. Registered by a fixture of tests/test_protocols.py.
"""

from __future__ import annotations

from typing import Any

from initiative.sim.protocols import Protocol
from initiative.sim.protocols.net import COUNT_KEYS, NetPerson


class OneATick(Protocol):
    name = "one-a-tick"
    title = "toy: the net person, one robot move per tick"
    unit_name = "planned moves"
    count_keys = COUNT_KEYS
    ddof = 1

    def make_person(self, host, day_input: Any) -> NetPerson:
        return NetPerson(host)

    def harness_cap(self, cfg: Any) -> int | None:
        return 1

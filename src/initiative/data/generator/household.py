"""One generated household: a home, its person(s), and their days, from one seeded random stream.

Nothing here touches the disk; :mod:`initiative.data.generator` writes what :func:`generate_household`
returns. Determinism: every random draw comes from one ``random.Random`` seeded from (seed, index), and
nothing iterates over a set or a hash-ordered container, so the same arguments give the same bytes on
any machine and in any worker.
"""

from __future__ import annotations

import hashlib
import heapq
from bisect import bisect
from itertools import accumulate
import math
import random
from dataclasses import dataclass, field
from typing import Any, Sequence

from ..compact import FORMAT, FORMAT_VERSION
from ..model import HOME_ID
from .library import Activity, Library, Step

DT = 10
DAY_START = 360
DAY_END = 1440
NUM_TICKS = (DAY_END - DAY_START) // DT + 1
HOME_SENTINEL = -2  # "the object's own home" among destination candidates


def household_seed(seed: int, index: int) -> int:
    """The seed of household ``index`` of a generation run: independent of how many are generated or by whom."""
    digest = hashlib.sha256(f"initiative-generator:{seed}:{index}".encode()).digest()
    return int.from_bytes(digest[:8], "big")


def sub_rng(seed: int, *keys: object) -> random.Random:
    """A random stream for one named decision (the habits around one object token, say).

    Keyed streams keep a household's furnishing and habits the same for what two variants of its repertoire
    share, so the volume measured on probe days holds for the household that is finally written.
    """
    digest = hashlib.sha256(repr((seed, keys)).encode()).digest()
    return random.Random(int.from_bytes(digest[:8], "big"))


def household_key(index: int, total: int | None = None) -> str:
    width = max(4, len(str(max(0, (total or 1) - 1))))
    return f"g{index:0{width}d}"


# ------------------------------------------------------------------------------------------------
# the home


@dataclass
class Home:
    nodes: list[dict] = field(default_factory=list)  # meta.json node records, in id order of creation
    static_parent: dict[int, int] = field(default_factory=dict)
    places: dict[str, list[int]] = field(default_factory=dict)  # room/furniture class -> node ids
    objects: dict[str, list[int]] = field(default_factory=dict)  # object class -> node ids
    home_of: dict[int, int] = field(default_factory=dict)  # object -> where it is kept
    cls_of: dict[int, str] = field(default_factory=dict)
    room_of: dict[int, int] = field(default_factory=dict)
    next_furniture: int = 100
    next_object: int = 1000

    def add_object(self, lib: Library, cls: str, rng: random.Random) -> int | None:
        spec = lib.objects[cls]
        homes = [h for h in spec.home if h in self.places]
        if not homes:
            return None
        # first listed place that exists is the usual one; sometimes a household keeps it elsewhere
        place_cls = homes[0] if len(homes) == 1 or rng.random() < 0.6 else rng.choice(homes)
        parent = rng.choice(self.places[place_cls])
        nid = self.next_object
        self.next_object += 1
        self.nodes.append({"id": nid, "class": cls, "category": "placable_objects", "kind": "object", "movable": True})
        self.objects.setdefault(cls, []).append(nid)
        self.home_of[nid] = parent
        self.cls_of[nid] = cls
        return nid


def build_home(lib: Library, rng: random.Random) -> Home:
    home = Home()
    home.nodes.append({"id": HOME_ID, "class": "home", "category": "Home", "kind": "home", "movable": False,
                       "room": None})
    home.static_parent[HOME_ID] = None  # type: ignore[assignment]
    room_id = 1
    rooms_of: dict[str, list[int]] = {}
    for spec in lib.rooms:
        n = rng.randint(*spec.count) if rng.random() < spec.prob else 0
        for _ in range(n):
            rid = room_id
            room_id += 1
            home.nodes.append({"id": rid, "class": spec.cls, "category": "Rooms", "kind": "room", "movable": False,
                               "room": None})
            home.static_parent[rid] = HOME_ID
            home.places.setdefault(spec.cls, []).append(rid)
            home.cls_of[rid] = spec.cls
            rooms_of.setdefault(spec.cls, []).append(rid)
            made: dict[str, list[int]] = {}
            for fcls, lo, hi in spec.furniture:
                for _ in range(rng.randint(lo, hi)):
                    made.setdefault(fcls, []).append(_add_furniture(home, fcls, rid, rid))
            for fcls, base in spec.on.items():
                if fcls in made and base in made:
                    for fid in made[fcls]:
                        home.static_parent[fid] = made[base][0]
    for fcls, rcls in lib.ensure.items():
        if fcls not in home.places and rcls in rooms_of:
            rid = rooms_of[rcls][0]
            _add_furniture(home, fcls, rid, rid)
    return home


def _add_furniture(home: Home, cls: str, room: int, parent: int) -> int:
    fid = home.next_furniture
    home.next_furniture += 1
    home.nodes.append({"id": fid, "class": cls, "category": "Furniture", "kind": "furniture", "movable": False,
                       "room": room})
    home.static_parent[fid] = parent
    home.places.setdefault(cls, []).append(fid)
    home.cls_of[fid] = cls
    home.room_of[fid] = room
    return fid


# ------------------------------------------------------------------------------------------------
# the person


@dataclass
class Person:
    repertoire: list[str]
    shift: dict[str, float]  # activity -> minutes added to its library start time
    sd_scale: float
    occ_prob: dict[tuple[str, bool, int], float]  # (activity, weekend, occurrence) -> this person's daily chance
    variant_weights: dict[tuple[str, int], list[float]]  # (activity, part) -> weights
    obj_prefs: dict[str, tuple[list[int], list[float]]] = field(default_factory=dict)
    dest_prefs: dict[tuple[str, ...], tuple[list, list[float]]] = field(default_factory=dict)
    cum: dict = field(default_factory=dict)  # cumulative weights of the above and of variant_weights, by key
    target_moves: float = 0.0
    expected_moves: float = 0.0
    base: list[str] = field(default_factory=list)  # always + chosen activities
    filler_order: list[str] = field(default_factory=list)  # fillers in the order this person takes them up
    volume_ratio: float = 1.0  # realised / estimated moves per day, measured on probe days
    volume_offset: float = 0.0  # moves per day the reuse habit adds (or, leaving dishes by the sink, removes)
    step_prob: dict[tuple[str, int, int, int], float] = field(default_factory=dict)  # (act, part, variant, step)
    habit_seed: int = 0  # keys the streams of this person's object and place preferences
    follow_prob: dict[tuple[str, int], float] = field(default_factory=dict)  # (act, follow-up index)
    target_share: float = 0.0  # first-move share aimed at (0: not calibrated)
    rotate: float = 1.0  # chance of taking a fresh copy (the next plate) rather than the one already used today
    put_away: float = 1.0  # chance that washing up puts a dish back where it is kept (else it stays by the sink)
    stray_fresh: float = 0.0  # chance that a one-off move is of something the day's routine did not touch
    extra_one_offs: float = 0.0  # one-off moves a day beyond the library's rate, where fillers cannot reach the target
    reuse: float = 0.0  # the scalar behind rotate, stray_fresh and put_away (see set_reuse_habit)
    share_trials: list = field(default_factory=list)  # (reuse, first-move share) measured on probe days


REUSE_RANGE = (-2.0, 2.0)
REUSE_PRIOR = 1.0  # where the search starts and the volume is measured: the median habit of seeds 0-3 (calibration)
SHARE_SLOPE = 0.045  # first-move share per unit of the reuse habit: a first guess that measurements then refine


def share_slope(trials: Sequence[tuple[float, float]], fallback: float = SHARE_SLOPE) -> float:
    """The share's change per unit of reuse habit between the last two trials on one random stream."""
    if len(trials) >= 2:
        (k0, s0), (k1, s1) = trials[-2], trials[-1]
        if abs(k1 - k0) > 1e-3 and (s1 - s0) / (k1 - k0) > 0.005:
            return (s1 - s0) / (k1 - k0)
    return fallback


def next_reuse_habit(kappa: float, share: float, target: float, slope: float) -> float:
    """A secant step towards the target share (at most one unit of the habit at a time)."""
    step = max(-1.0, min(1.0, (target - share) / slope))
    return max(REUSE_RANGE[0], min(REUSE_RANGE[1], kappa + step))


def set_reuse_habit(person: Person, kappa: float) -> None:
    """One scalar for how much of a person's day is the same few objects again: -2 .. 2 (REUSE_RANGE).

    Below 0 the person takes the copy they already used again (the washed mug) instead of the next one off the
    shelf (always from -1 down); from 0 to 1 their stray moves (the book left on the stairs) are more and more of
    things the routine did not touch that day; above 1 they also leave washed dishes on the rack by the sink
    instead of putting them away. Each changes how often an object moves again in a day, and so the share of
    moves that are an object's first of the day.

    This is the rule the generator has run since the calibration (an earlier rule, put-away first, was left
    defined above it and never ran); keeping it keeps every generated household, and the embedded fingerprint,
    as they were. ``rotate`` is clipped at 0 below -1, where it was negative: it is only compared with a
    uniform draw in [0, 1), so the draws and the output are the same.
    """
    kappa = max(REUSE_RANGE[0], min(REUSE_RANGE[1], kappa))
    person.reuse = kappa
    person.rotate = max(0.0, min(1.0, 1.0 + kappa))
    person.stray_fresh = max(0.0, min(1.0, kappa))
    person.put_away = min(1.0, 2.0 - kappa)


def _dirichlet(rng: random.Random, n: int, conc: float) -> list[float]:
    w = [max(rng.gammavariate(conc, 1.0), 1e-6) for _ in range(n)]
    s = sum(w)
    return [x / s for x in w]


def _step_count(lib: Library, act: Activity, person: "Person | None" = None) -> float:
    """Expected moves of one run of an activity (with its follow-ups), ignoring merges within a tick."""
    total = 0.0
    dish_moves = 0.0
    for pi, part in enumerate(act.parts):
        weights = person.variant_weights[(act.name, pi)] if person else [v.weight for v in part.variants]
        wsum = sum(weights)
        for vi, (v, w) in enumerate(zip(part.variants, weights)):
            share = part.prob * w / wsum
            if share <= 0:
                continue
            seen: list[str] = []
            for si, s in enumerate(v.steps):
                p = person.step_prob[(act.name, pi, vi, si)] if person else s.prob
                total += share * p
                if s.obj and s.obj not in seen and any(lib.objects[c].dish for c in s.obj.split("|")):
                    seen.append(s.obj)
                    dish_moves += share * p
    for fi, f in enumerate(act.then):
        total += (person.follow_prob[(act.name, fi)] if person else f.prob) * 2 * dish_moves
    return total


def active_variants(person: "Person", act: Activity, pi: int):
    """The variants of a part this person ever plays (a person has a few breakfasts, not the whole book)."""
    return [v for v, w in zip(act.parts[pi].variants, person.variant_weights[(act.name, pi)]) if w > 0]


def habit_probability(p: float, rng: random.Random, strength: float) -> float:
    """A person turns the library's chance into a habit: mostly done or mostly not, with the library's odds.

    ``strength`` 0 keeps the library's chance; 1 makes it a firm habit (done on 88-100 % of days, or on
    0-8 %). People are more regular than a population average, which is what HOMER+'s day-to-day overlap shows.
    """
    if p <= 0.0 or p >= 1.0:
        return p
    habit = rng.uniform(0.88, 1.0) if rng.random() < p else rng.uniform(0.0, 0.08)
    return (1 - strength) * p + strength * habit


def expected_moves_per_day(lib: Library, name: str, person: "Person | None" = None) -> float:
    act = lib.activities[name]
    per_run = _step_count(lib, act, person)
    if person is None:
        wd = sum(o.prob for o in act.weekday)
        we = sum(o.prob for o in act.weekend)
    else:
        wd = sum(person.occ_prob[(name, False, i)] * (1 - _away_share(lib, person, name, o.start, False))
                 for i, o in enumerate(act.weekday))
        we = sum(person.occ_prob[(name, True, i)] * (1 - _away_share(lib, person, name, o.start, True))
                 for i, o in enumerate(act.weekend))
    return per_run * (5 * wd + 2 * we) / 7


def _away_share(lib: Library, person: "Person", name: str, start: int, weekend: bool) -> float:
    """Chance that an activity starting at ``start`` falls while the person is out (so it is dropped)."""
    if lib.activities[name].away:
        return 0.0
    t = start + person.shift[name]
    share = 0.0
    for a in person.repertoire:
        act = lib.activities[a]
        if not act.away:
            continue
        for i, o in enumerate(act.weekend if weekend else act.weekday):
            s0 = o.start + person.shift[a]
            if s0 <= t < s0 + sum(act.duration) / 2:
                share = max(share, person.occ_prob[(a, weekend, i)])
    return share


def build_person(lib: Library, rng: random.Random, target_scale: float = 1.0) -> Person:
    ps = lib.person
    occ_prob = {}
    for name, act in lib.activities.items():
        for i, o in enumerate(act.weekday):
            occ_prob[(name, False, i)] = habit_probability(o.prob, rng, ps.habit_strength)
        for i, o in enumerate(act.weekend):
            same = i < len(act.weekday) and o.prob == act.weekday[i].prob and rng.random() < 0.7
            occ_prob[(name, True, i)] = occ_prob[(name, False, i)] if same else habit_probability(o.prob, rng, ps.habit_strength)
    day_shift = rng.gauss(0, ps.day_shift_sd)
    shift = {a: day_shift + rng.gauss(0, ps.activity_shift_sd) for a in lib.activities}
    weights = {}
    for name, act in lib.activities.items():
        for i, part in enumerate(act.parts):
            d = _dirichlet(rng, len(part.variants), ps.preference_concentration)
            w = [v.weight * x for v, x in zip(part.variants, d)]
            # keep the variants that make up most of this person's habit; the rest they never do
            order = sorted(range(len(w)), key=lambda j: -w[j])
            keep, acc = [], 0.0
            for j in order:
                keep.append(j)
                acc += w[j]
                if acc >= 0.8 * sum(w) or len(keep) >= ps.max_variants:
                    break
            weights[(name, i)] = [w[j] if j in keep else 0.0 for j in range(len(w))]
    step_prob = {}
    follow_prob = {}
    for name, act in lib.activities.items():
        for pi, part in enumerate(act.parts):
            for vi, v in enumerate(part.variants):
                for si, st in enumerate(v.steps):
                    step_prob[(name, pi, vi, si)] = habit_probability(st.prob, rng, ps.habit_strength)
        for fi, f in enumerate(act.then):
            follow_prob[(name, fi)] = habit_probability(f.prob, rng, ps.habit_strength)
    person = Person(repertoire=[], shift=shift, sd_scale=rng.uniform(*ps.time_sd_scale), occ_prob=occ_prob,
                    variant_weights=weights, step_prob=step_prob, follow_prob=follow_prob,
                    habit_seed=rng.getrandbits(64))
    rep = list(ps.always)
    for options, lo, hi, weights in ps.choose:
        left = [(o, w) for o, w in zip(options, weights) if o not in rep]
        for _ in range(min(len(left), rng.randint(lo, hi))):
            pick = rng.choices(range(len(left)), [w for _, w in left])[0]
            rep.append(left.pop(pick)[0])
    person.base = list(rep)
    person.repertoire = list(rep)
    person.target_moves = rng.uniform(*ps.moves_per_day) * target_scale
    if ps.first_move_share:
        person.target_share = sub_rng(person.habit_seed, "share").uniform(*ps.first_move_share)
    person.filler_order = [f for f in ps.filler if f not in rep]
    rng.shuffle(person.filler_order)
    select_fillers(lib, person)
    return person


MAX_EXTRA_ONE_OFFS = 4.0
ONE_OFF_SLACK = 2.0  # moves/day a routine may fall short of its target before stray moves make up the rest


def select_fillers(lib: Library, person: Person, max_objects: int | None = None) -> None:
    """Take up fillers in the person's order until the expected daily moves reach the target.

    The estimate is the library's expected moves per run times this person's chances, divided by
    ``volume_ratio`` (what probe days showed the estimate to over- or under-count). With ``max_objects``,
    a filler that would need more object classes than the home may hold is skipped.
    """
    rep = list(person.base)
    person.repertoire = rep
    target = (person.target_moves - person.volume_offset) / person.volume_ratio
    expected = sum(expected_moves_per_day(lib, a, person) for a in rep)
    for f in person.filler_order:
        e = expected_moves_per_day(lib, f, person)
        if expected + e / 2 > target:
            continue
        if max_objects is not None:
            person.repertoire = rep + [f]
            need = len(person_tokens(lib, person)[0])
            person.repertoire = rep
            if need > max_objects:
                continue
        rep.append(f)
        expected += e
    person.repertoire = rep
    person.expected_moves = expected * person.volume_ratio + person.volume_offset
    # a home too small for more activities: the rest of the volume as stray moves, up to MAX_EXTRA_ONE_OFFS a day
    per_one_off = 1.0 + lib.one_off.put_back
    short = person.target_moves - person.expected_moves - ONE_OFF_SLACK
    person.extra_one_offs = max(0.0, min(MAX_EXTRA_ONE_OFFS, short / per_one_off)) if lib.one_off.rate > 0 else 0.0


def person_tokens(lib: Library, person: Person) -> tuple[list[str], list[tuple[str, ...]]]:
    """Object tokens and destination alternatives (a step's ``to``) of the person's repertoire, in a stable order."""
    objs: list[str] = []
    dests: list[tuple[str, ...]] = []
    for a in activity_closure(lib, person.repertoire):
        for pi in range(len(lib.activities[a].parts)):
            for v in active_variants(person, lib.activities[a], pi):
                for s in v.steps:
                    if s.obj and s.obj not in objs:
                        objs.append(s.obj)
                    for d in s.to:
                        if d.startswith("@") and d[1:] not in objs:
                            objs.append(d[1:])
                    if s.to not in dests:
                        dests.append(s.to)
    return objs, dests


def activity_closure(lib: Library, names: Sequence[str]) -> list[str]:
    """The activities plus the follow-ups they can trigger."""
    out = list(names)
    for a in out:
        out += [f.activity for f in lib.activities[a].then if f.activity not in out]
    return out


def furnish_objects(lib: Library, home: Home, persons: Sequence[Person], seed: int, reserve: int = 0) -> None:
    """Create the objects the routines need, then optional alternatives and copies, then distractors.

    Every object token gets one of its classes; the other alternatives (a cup beside the mug) and extra
    copies come while there is room under ``person.max_movable`` (less ``reserve`` for objects a scenario
    adds later); distractors are objects nobody in the routine moves, as every real home has. Each decision
    has its own keyed stream (:func:`sub_rng`), so it does not depend on what else the repertoire holds.
    """
    cap = lib.person.max_movable - reserve
    required: list[str] = []
    optional: list[str] = []
    for pi, p in enumerate(persons):
        for token in person_tokens(lib, p)[0]:
            classes = token.split("|")
            r = sub_rng(seed, "token", token)
            if any(c in required for c in classes):
                first = next(c for c in classes if c in required)
            else:
                first = r.choice(classes)
                # the first person's routine is sized to fit; a second person's only where there is room
                if pi > 0 and len(required) >= cap - lib.person.distractors[0]:
                    continue
                required.append(first)
            optional += [c for c in classes if c != first and c not in optional and r.random() < 0.5]
    made: dict[str, int] = {}

    def add(cls: str) -> int | None:
        made[cls] = made.get(cls, 0) + 1
        return home.add_object(lib, cls, sub_rng(seed, "place", cls, made[cls]))

    for cls in required:
        add(cls)
    dr = sub_rng(seed, "distractors")
    n_distractors = dr.randint(*lib.person.distractors)
    extras = [c for c in optional if c not in required]
    extras += [c for c in required for _ in range(sub_rng(seed, "copies", c).randint(*lib.objects[c].copies) - 1)]
    sub_rng(seed, "extras").shuffle(extras)
    for cls in extras:
        if len(home.home_of) >= cap - n_distractors:
            break
        add(cls)
    named = {c for p in persons for token in person_tokens(lib, p)[0] for c in token.split("|")}
    unused = [c for c in lib.objects if c not in home.objects and c not in named]  # else a routine would use it
    dr.shuffle(unused)
    for cls in unused:
        if n_distractors <= 0 or len(home.home_of) >= cap:
            break
        if add(cls) is not None:
            n_distractors -= 1


def set_preferences(lib: Library, home: Home, person: Person) -> None:
    """Per-person habits: which of the alternatives (mug or cup, which table) is used how often.

    A destination candidate is a node id, ``HOME_SENTINEL`` (the object's own home) or an object token
    (``"@bowl"``: into the object bound to it).
    """
    conc = lib.person.preference_concentration
    objs, dests = person_tokens(lib, person)
    person.cum = {}
    for token in objs:
        cands = [o for c in token.split("|") for o in home.objects.get(c, [])]
        person.obj_prefs[token] = (cands, _dirichlet(sub_rng(person.habit_seed, "obj", token), len(cands), conc)
                                   if cands else [])
    for token in dests:
        cands: list = []
        for c in token:
            if c == "home":
                cands.append(HOME_SENTINEL)
            elif c.startswith("@"):
                if person.obj_prefs[c[1:]][0]:
                    cands.append(c)
            else:
                cands += home.places.get(c, [])
        person.dest_prefs[token] = (cands, _dirichlet(sub_rng(person.habit_seed, "dest", token), len(cands), conc)
                                    if cands else [])
    # drop activities whose script cannot be played in this home (a needed object or place is missing)
    feasible = []
    for a in person.repertoire:
        ok = True
        for name in activity_closure(lib, [a]):
            for pi in range(len(lib.activities[name].parts)):
                for v in active_variants(person, lib.activities[name], pi):
                    for s in v.steps:
                        if s.obj and not person.obj_prefs[s.obj][0]:
                            ok = False
                        if not person.dest_prefs[s.to][0]:
                            ok = False
        if ok:
            feasible.append(a)
    person.repertoire = feasible


# ------------------------------------------------------------------------------------------------
# days


@dataclass
class Instance:
    start: int
    end: int
    activity: str
    person: int
    parent_dirty: list[int] | None = None
    dirty: list[int] = field(default_factory=list)  # dishes a meal left out (for the washing up)
    parent_moved: list[int] | None = None
    moved: list[int] = field(default_factory=list)  # every object it moved (for a tidy-up follow-up)


@dataclass
class DayRules:
    """What the scenarios change on one day (empty for an ordinary day)."""

    away: bool = False
    shift: dict[str, float] = field(default_factory=dict)  # activity -> minutes
    replace: dict[int, int] = field(default_factory=dict)  # old object -> new object
    redirect: dict[tuple[int, int], int] = field(default_factory=dict)  # (object, destination) -> new destination
    persons: list[int] = field(default_factory=lambda: [0])  # who is at home and acting that day


def _weighted(rng: random.Random, items: Sequence[int], weights: Sequence[float]) -> int:
    return items[0] if len(items) == 1 else rng.choices(items, weights)[0]


def _int(rng: random.Random, lo: int, hi: int) -> int:
    """``randint`` without its overhead (this is the generator's hottest call)."""
    return lo + int(rng.random() * (hi - lo + 1))


def plan_day(lib: Library, person: Person, pid: int, weekend: bool, rules: DayRules,
             rng: random.Random) -> list[Instance]:
    """The day's activity instances in time order, not overlapping, away spans respected."""
    pending: list[tuple[int, int, Instance]] = []
    seq = 0
    for name in person.repertoire:
        act = lib.activities[name]
        for i, occ in enumerate(act.weekend if weekend else act.weekday):
            if rng.random() >= person.occ_prob[(name, weekend, i)]:
                continue
            start = occ.start + person.shift[name] + rules.shift.get(name, 0.0) + rng.gauss(0, occ.sd * person.sd_scale)
            dur = _int(rng, *act.duration)
            inst = Instance(int(round(start)), 0, name, pid)
            inst.end = inst.start + dur
            heapq.heappush(pending, (inst.start, seq, inst))
            seq += 1
    away_spans = [(i.start, i.end) for _, _, i in pending if lib.activities[i.activity].away]
    placed: list[Instance] = []
    cursor = DAY_START
    while pending:
        nominal, _, inst = heapq.heappop(pending)
        act = lib.activities[inst.activity]
        if not act.away and inst.parent_dirty is None and any(a <= nominal < b for a, b in away_spans):
            continue
        dur = inst.end - inst.start
        start = max(nominal, cursor + (_int(rng, 0, 4) if placed else 0))
        if start >= DAY_END - 5:
            continue
        inst.start, inst.end = start, start + dur
        cursor = inst.end
        placed.append(inst)
        for fi, f in enumerate(act.then):
            if rng.random() < person.follow_prob[(act.name, fi)]:
                fa = lib.activities[f.activity]
                fu = Instance(inst.end + _int(rng, *f.delay), 0, f.activity, pid, parent_dirty=inst.dirty,
                              parent_moved=inst.moved)
                fu.end = fu.start + _int(rng, *fa.duration)
                heapq.heappush(pending, (fu.start, seq, fu))
                seq += 1
    return placed


def _step_time(inst: Instance, s: Step, rng: random.Random) -> int:
    t = inst.end - s.offset if s.from_end else inst.start + s.offset
    t += int(rng.random() * 3)
    return min(max(t, inst.start), inst.end)


def run_instance(lib: Library, home: Home, person: Person, inst: Instance, state: dict[int, int], rules: DayRules,
                 rng: random.Random, moves: list[tuple[int, int, int, int]], used: set[int] | None = None,
                 habit_rng: random.Random | None = None) -> None:
    """Play one activity's script against the running arrangement, appending (t, seq, obj, dst) moves.

    The reuse habit's draws come from ``habit_rng``, so the main stream is consumed the same whatever the
    habit: replaying a household with another habit changes that habit's effect, not the rest of the days.
    """
    hrng = habit_rng or rng
    act = lib.activities[inst.activity]
    chosen: list[tuple[int, int, Step]] = []
    for pi, part in enumerate(act.parts):
        if part.prob < 1.0 and rng.random() >= part.prob:
            continue
        vkey = (act.name, pi)
        cum = person.cum.get(vkey)
        if cum is None:
            cum = person.cum[vkey] = list(accumulate(person.variant_weights[vkey]))
        vi = bisect(cum, rng.random() * cum[-1], 0, len(cum) - 1)  # what random.choices does, without its overhead
        skey = (act.name, pi, vi)
        probs = person.cum.get(skey)
        if probs is None:
            probs = person.cum[skey] = [person.step_prob[(act.name, pi, vi, si)]
                                        for si in range(len(part.variants[vi].steps))]
        start, end = inst.start, inst.end
        for s, p in zip(part.variants[vi].steps, probs):
            if p < 1.0 and rng.random() >= p:
                continue
            t = (end - s.offset if s.from_end else start + s.offset) + int(rng.random() * 3)  # as _step_time
            chosen.append((start if t < start else end if t > end else t, len(chosen), s))
    chosen.sort()
    binding: dict[str, int] = {}

    def bind(token: str) -> int:
        if token not in binding:
            cands, weights = person.obj_prefs[token]
            if len(cands) > 1:
                u = rng.random()  # drawn whatever the arrangement, so the stream does not depend on it
                # prefer an object that is in its place (the clean mug, not the one in the sink)
                free = [(c, w) for c, w in zip(cands, weights)
                        if state[rules.replace.get(c, c)] == home.home_of[rules.replace.get(c, c)]]
                if free and len(free) < len(cands):
                    cands, weights = [c for c, _ in free], [w for _, w in free]
                cum = list(accumulate(weights))
                obj = cands[bisect(cum, u * cum[-1], 0, len(cands) - 1)]
            else:
                obj = cands[0]
            if used is not None and obj in used and (person.rotate >= 1.0 or hrng.random() < person.rotate):
                # identical copies rotate: the plate used at breakfast is washed, the next one off the stack is taken
                fresh = [c for c in cands if c != obj and c not in used and home.cls_of[c] == home.cls_of[obj]]
                if fresh:
                    obj = fresh[0]
            binding[token] = rules.replace.get(obj, obj)
        return binding[token]

    meal = bool(act.then)
    for t, _, s in chosen:
        if s.dishes:
            for obj in list(dict.fromkeys((inst.parent_moved if s.leftovers else inst.parent_dirty) or ())):
                dst = _destination(home, person, s.to, obj, bind, rng)
                if (dst == home.home_of[obj] and not s.leftovers and person.put_away < 1.0
                        and hrng.random() >= person.put_away):
                    continue  # washed, left on the rack by the sink
                dst = rules.redirect.get((obj, dst), dst) if dst is not None else None
                if dst is not None and state[obj] != dst and state[obj] != home.home_of[obj]:
                    moves.append((t, len(moves), obj, dst))
                    state[obj] = dst
            continue
        assert s.obj is not None
        obj = bind(s.obj)
        dst = _destination(home, person, s.to, obj, bind, rng)
        if dst is None:
            continue
        dst = rules.redirect.get((obj, dst), dst)
        if dst == obj or state[obj] == dst:
            continue
        moves.append((t, len(moves), obj, dst))
        state[obj] = dst
        inst.moved.append(obj)
        if used is not None:
            used.add(obj)
        if meal and lib.objects[home.cls_of[obj]].dish and dst != home.home_of[obj]:
            inst.dirty.append(obj)


def _destination(home: Home, person: Person, alts: tuple[str, ...], obj: int, bind, rng: random.Random) -> int | None:
    cands, weights = person.dest_prefs[alts]
    if len(cands) > 1:
        cum = person.cum.get(alts)
        if cum is None:
            cum = person.cum[alts] = list(accumulate(weights))
        pick = cands[bisect(cum, rng.random() * cum[-1], 0, len(cands) - 1)]
    else:
        pick = cands[0]
    if isinstance(pick, str):
        target = bind(pick[1:])
        return target if target != obj else None
    return home.home_of[obj] if pick == HOME_SENTINEL else pick


def one_off_moves(lib: Library, home: Home, rng: random.Random, moves: list[tuple[int, int, int, int]],
                  routine_objects: list[int], rules: "DayRules | None" = None, fresh: float = 0.0,
                  extra_rate: float = 0.0) -> None:
    """Occasional moves outside any activity (a book left on the stairs), of objects the routine uses."""
    spec = lib.one_off
    rate = spec.rate + extra_rate
    if rate <= 0:
        return
    count, acc = 0, rng.expovariate(rate)
    while acc < 1.0:
        count += 1
        acc += rng.expovariate(rate)
    objects = routine_objects
    if not objects:
        return
    surfaces = [n["id"] for n in home.nodes if n["kind"] == "furniture"]
    touched = {m[2] for m in moves} if fresh > 0 else ()
    for _ in range(count):
        obj = rng.choice(objects)
        if fresh > 0 and obj in touched and rng.random() < fresh:
            untouched = [o for o in objects if o not in touched]
            if untouched:
                obj = rng.choice(untouched)
        dst = rng.choice(surfaces)
        t = _int(rng, spec.earliest, spec.latest)
        moves.append((t, len(moves), obj, dst))
        if rng.random() < spec.put_back:
            back = home.home_of[obj]
            if rules is not None:
                back = rules.redirect.get((obj, back), back)
            moves.append((t + _int(rng, 10, 180), len(moves), obj, back))


def tick_events(home: Home, moves: list[tuple[int, int, int, int]]) -> list[dict]:
    """Minute-level moves -> the net change of each object per 10-minute tick, as the compact format records."""
    moves.sort()
    state = dict(home.home_of)
    events: list[dict] = []
    ticks = [DAY_START + max(1, -((DAY_START - m[0]) // DT)) * DT for m in moves]  # ceil, in integers
    i = 0
    n = len(moves)
    while i < n:
        tick = ticks[i]
        if tick > DAY_END:
            break
        last: dict[int, int] = {}
        while i < n and ticks[i] == tick:
            last[moves[i][2]] = moves[i][3]
            i += 1
        tick_events_ = []
        for obj, dst in last.items():
            if dst != state[obj]:
                tick_events_.append({"t": tick, "obj": obj, "from": state[obj], "to": dst})
        for e in tick_events_:
            state[e["obj"]] = e["to"]
        tick_events_.sort(key=lambda e: (home.cls_of[e["obj"]], e["obj"]))
        events += tick_events_
    return drop_bounces(events)


def drop_bounces(events: list[dict]) -> list[dict]:
    """Remove an object's there-and-back within two consecutive ticks (X->Y at t, Y->X at t+dt).

    Such a pair is a few minutes' use that the 10-minute record would barely show, and HOMER+ has none; keeping
    it would make even the one-tick Oracle's move for t+dt a no-op (the object is back where it goes).
    """
    while True:
        last: dict[int, int] = {}
        drop: set[int] = set()
        for i, e in enumerate(events):
            j = last.get(e["obj"])
            if j is not None and j not in drop and events[j]["t"] == e["t"] - DT and events[j]["from"] == e["to"]:
                drop.update((i, j))
                last.pop(e["obj"])
                continue
            last[e["obj"]] = i
        if not drop:
            return events
        events = [e for i, e in enumerate(events) if i not in drop]


# ------------------------------------------------------------------------------------------------
# the household


@dataclass
class Generated:
    key: str
    meta: dict
    days: dict[str, dict[str, dict]]  # split -> file stem -> day record
    lines: dict[str, list[list]] = field(default_factory=dict)  # "split/stem" -> fine script lines


def split_of(days: int) -> int:
    """Test days at the end of the stream, in HOMER+'s proportion (10 of 75)."""
    return 0 if days < 4 else max(1, round(days * 10 / 75))


PROBE_DAYS = 14
VOLUME_ROUNDS = 2
SHARE_ROUNDS = 4


def calibrate_volume(lib: Library, home: Home, persons: list[Person], reserve: int, rng: random.Random,
                     furnish_seed: int = 0) -> None:
    """Measure the first person's realised moves per day, then first-move share, on probe days; adjust both.

    The probe plays two weeks on a copy of the home with a forked random stream (discarded afterwards), so the
    estimate's systematic errors (moves merged within a tick, activities dropped while away, put-backs of
    objects already home) are corrected per household instead of by a global fudge factor. Volume is corrected
    first, by re-selecting the fillers; then, with the repertoire fixed, the first-move share (where the
    library gives a target) by the person's reuse habit (:func:`set_reuse_habit`), in secant steps. Every
    round replays the same random stream, so what changes between rounds is the person, not the luck of the
    draw; :func:`settle_share` finishes the share on the written days.
    """
    max_objects = lib.person.max_movable - reserve - lib.person.distractors[0]
    person = persons[0]
    set_reuse_habit(person, REUSE_PRIOR if person.target_share > 0 else 0.0)
    select_fillers(lib, person, max_objects)
    probe_seed = rng.getrandbits(64)
    for _round in range(VOLUME_ROUNDS):
        realised, _share = _probe(lib, home, persons, reserve, furnish_seed, probe_seed)
        realised -= person.extra_one_offs * (1.0 + lib.one_off.put_back)
        estimate = person.expected_moves
        if estimate <= 0:
            break
        new_ratio = max(0.5, min(1.5, person.volume_ratio * realised / estimate))
        settled = abs(new_ratio - person.volume_ratio) < 0.05 * person.volume_ratio
        person.volume_ratio = new_ratio
        select_fillers(lib, person, max_objects)
        if settled:
            break
    if person.target_share <= 0:
        return
    for _round in range(SHARE_ROUNDS):
        _realised, share = _probe(lib, home, persons, reserve, furnish_seed, probe_seed)
        if abs(share - person.target_share) <= SHARE_TOLERANCE:
            break
        person.share_trials.append((person.reuse, share))
        kappa = next_reuse_habit(person.reuse, share, person.target_share, share_slope(person.share_trials))
        if abs(kappa - person.reuse) < 1e-3:
            break
        set_reuse_habit(person, kappa)


_PROBE_HOMES: dict = {}  # the furnished copy of the last probed repertoire (the share rounds keep it)


def _probe(lib: Library, home: Home, persons: list[Person], reserve: int, furnish_seed: int,
           probe_seed: int) -> tuple[float, float]:
    """Moves per day and first-move share of the first person's probe days (on copies; nothing is kept)."""
    import copy

    key = (id(home), probe_seed, tuple(tuple(p.repertoire) for p in persons))
    measured = (key, persons[0].reuse, persons[0].extra_one_offs)
    if _PROBE_HOMES.get("measured", (None,))[0] == measured:
        return _PROBE_HOMES["measured"][1]  # the same person on the same days: the same figures
    prng = random.Random(probe_seed)
    if key in _PROBE_HOMES:
        h, ps, routine = _PROBE_HOMES[key]
        set_reuse_habit(ps[0], persons[0].reuse)
        ps[0].extra_one_offs = persons[0].extra_one_offs
    else:
        h = copy.deepcopy(home)
        ps = [copy.deepcopy(p) for p in persons]
        furnish_objects(lib, h, ps, furnish_seed, reserve=reserve)
        for p in ps:
            set_preferences(lib, h, p)
        routine = list(dict.fromkeys(o for p in ps for cands, _w in p.obj_prefs.values() for o in cands))
        _PROBE_HOMES.clear()
        _PROBE_HOMES[key] = (h, ps, routine)
    total = first = 0
    for d in range(PROBE_DAYS):
        moves: list[tuple[int, int, int, int]] = []
        state = dict(h.home_of)
        used: set[int] = set()
        hrng = random.Random(prng.getrandbits(64))
        instances = plan_day(lib, ps[0], 0, d % 7 >= 5, DayRules(), prng)
        for inst in instances:
            run_instance(lib, h, ps[0], inst, state, DayRules(), prng, moves, used, hrng)
        one_off_moves(lib, h, hrng, moves, routine, fresh=ps[0].stray_fresh, extra_rate=ps[0].extra_one_offs)
        events = tick_events(h, moves)
        total += len(events)
        first += len({e["obj"] for e in events})
    result = total / PROBE_DAYS, (first / total if total else 0.0)
    _PROBE_HOMES["measured"] = (measured, result)
    return result


def script_rows(home: Home, moves: list[tuple[int, int, int, int]]) -> list[list]:
    """The day's minute-level moves as the person's fine script lines (``script_lines.json`` rows, in play
    order), for ``--protocol paper``: what the day's events are the per-tick net of, put-backs included.
    ``moves`` must be sorted (``tick_events`` sorts it); moves past the day's last tick are left out, as
    they are from the events."""
    rows = []
    for t, _seq, obj, dst in moves:
        if DAY_START + max(1, -((DAY_START - t) // DT)) * DT > DAY_END:
            break
        rows.append([float(t), obj, home.cls_of[obj], dst, home.cls_of[dst]])
    return rows


def play_days(lib: Library, home: Home, persons: list[Person], rules_of, days: int, weekday0: int, key: str,
              routine_objects: list[int], rng: random.Random) -> tuple[dict, list[str], list[int], dict]:
    """The household's days in order: the day records by split, the activity labels seen, moves per day,
    and each day's fine script lines by day name (``split/NNN``)."""
    n_test = split_of(days)
    n_train = days - n_test
    out_days: dict[str, dict[str, dict]] = {"train": {}, "test": {}}
    labels_seen: list[str] = ["idle"]
    total_events = []
    lines: dict[str, list[list]] = {}
    for d in range(days):
        rules = rules_of(d)
        weekend = (weekday0 + d) % 7 >= 5
        moves: list[tuple[int, int, int, int]] = []
        schedule: list[dict] = []
        labels = ["idle"] * NUM_TICKS
        hrng = random.Random(rng.getrandbits(64))  # the reuse habit's own stream (see run_instance)
        if not rules.away:
            instances = []
            for pid in rules.persons:
                p = persons[pid]
                instances += plan_day(lib, p, pid, weekend, rules, rng)
            instances.sort(key=lambda x: (x.start, x.person))
            state = dict(home.home_of)
            used: set[int] = set()
            for inst in instances:
                run_instance(lib, home, persons[inst.person], inst, state, rules, rng, moves, used, hrng)
            one_off_moves(lib, home, hrng, moves, [rules.replace.get(o, o) for o in routine_objects], rules,
                          fresh=persons[0].stray_fresh, extra_rate=persons[0].extra_one_offs)
            for inst in sorted(instances, key=lambda x: (x.person, x.start)):
                entry = {"name": inst.activity, "start": inst.start, "end": inst.end}
                if len(rules.persons) > 1:  # two people's activities may overlap; the loader checks each person's
                    entry["person"] = inst.person
                schedule.append(entry)
                if inst.activity not in labels_seen:
                    labels_seen.append(inst.activity)
                k0 = max(0, math.ceil((inst.start - DAY_START) / DT))
                for k in range(k0, NUM_TICKS):
                    if DAY_START + k * DT >= inst.end:
                        break
                    if inst.person == 0 or labels[k] == "idle":
                        labels[k] = inst.activity
            schedule.sort(key=lambda s: (s["start"], s["end"], s["name"]))
        else:
            labels = ["away"] * NUM_TICKS
            if "away" not in labels_seen:
                labels_seen.append("away")
        events = tick_events(home, moves)
        total_events.append(len(events))
        split, idx = ("train", d) if d < n_train else ("test", d - n_train)
        stem = f"{idx:03d}"
        out_days[split][stem] = {"household": f"Household{key}", "split": split, "index": idx,
                                 "source": {"generator": "initiative.data.generator", "day": d},
                                 "num_events": len(events), "events": events, "activity": labels,
                                 "schedule": schedule}
        lines[f"{split}/{stem}"] = script_rows(home, moves)
    return out_days, labels_seen, total_events, lines


FINAL_CHECKS = 2  # re-plays of the written days to bring the first-move share onto its target
SHARE_TOLERANCE = 0.006  # on probe days
FINAL_TOLERANCE = 0.010  # on the written days: a replay costs as much as the days themselves


def _first_move_share(out_days: dict) -> float:
    total = first = 0
    for files in out_days.values():
        for day in files.values():
            total += len(day["events"])
            first += len({e["obj"] for e in day["events"]})
    return first / total if total else 0.0


def settle_share(lib: Library, home: Home, persons: list[Person], plan, days: int, weekday0: int, key: str,
                 routine_objects: list[int], rng: random.Random) -> tuple[dict, list[str], list[int]]:
    """Play the days; where the first-move share misses the person's target, adjust the reuse habit and replay.

    Two weeks of probe days estimate the share only to about a point; the written days themselves are measured
    here, replayed from the same random state (so only the habit changes), on ordinary days (no scenario rules,
    the first person alone: a scenario's effect must show in the data, not be calibrated away). A household
    with a scenario is then played once more under its rules.
    """
    person = persons[0]
    start = rng.getstate()
    ordinary = (lambda d: DayRules()) if plan.scenarios else plan.rules
    tried: list[tuple[float, float]] = []  # (reuse, share) of the plays of the written days
    best = None  # (miss, reuse) of the plays so far
    for check in range(FINAL_CHECKS + 1):
        rng.setstate(start)
        played = play_days(lib, home, persons, ordinary, days, weekday0, key, routine_objects, rng)
        if person.target_share <= 0:
            break
        share = _first_move_share(played[0])
        miss = abs(share - person.target_share)
        if best is not None and miss > best[0] and check == FINAL_CHECKS:
            set_reuse_habit(person, best[1])  # the last step overshot: back to the best play
            rng.setstate(start)
            played = play_days(lib, home, persons, ordinary, days, weekday0, key, routine_objects, rng)
            break
        if best is None or miss < best[0]:
            best = (miss, person.reuse)
        if miss <= FINAL_TOLERANCE or check == FINAL_CHECKS:
            break
        tried.append((person.reuse, share))
        slope = share_slope(tried, share_slope(person.share_trials))
        kappa = next_reuse_habit(person.reuse, share, person.target_share, slope)
        if abs(kappa - person.reuse) < 1e-3:
            break  # at the end of the habit's range: as near as this household gets
        set_reuse_habit(person, kappa)
    if plan.scenarios:
        rng.setstate(start)
        played = play_days(lib, home, persons, plan.rules, days, weekday0, key, routine_objects, rng)
    return played


@dataclass
class HouseholdModel:
    """One generated household's person model: everything that makes its days except the day's own draws.

    The routine oracle (robots/routine_oracle.py) rebuilds it from the household's seed to sample other days
    from the same model; nothing else outside the generator sees it.
    """

    lib: Library
    home: Home
    persons: list[Person]
    plan: Any  # scenarios.ScenarioPlan
    weekday0: int
    routine_objects: list[int]
    key: str
    days: int

    def sample(self, rng: random.Random) -> dict:
        """Another draw of the whole day stream from the same model (day records by split, as written)."""
        return play_days(self.lib, self.home, self.persons, self.plan.rules, self.days, self.weekday0, self.key,
                         self.routine_objects, rng)[0]


def build_model(lib: Library, seed: int, index: int, days: int, scenarios: Sequence[Any] = (),
                total: int | None = None, key: str | None = None) -> tuple[HouseholdModel, tuple]:
    """The household's model and its played days (``play_days``'s result), exactly as ``generate_household`` makes them."""
    from .scenarios import apply_scenarios

    rng = random.Random(household_seed(seed, index))
    key = key or household_key(index, total)
    home = build_home(lib, rng)
    persons = [build_person(lib, rng)]
    plan = apply_scenarios(scenarios, lib, home, persons, days, rng)
    furnish_seed = rng.getrandbits(64)
    calibrate_volume(lib, home, persons, plan.reserve_objects, rng, furnish_seed)
    furnish_objects(lib, home, persons, furnish_seed, reserve=plan.reserve_objects)
    for p in persons:
        set_preferences(lib, home, p)
    routine_objects = list(dict.fromkeys(o for p in persons for cands, _w in p.obj_prefs.values() for o in cands))
    plan.finish(lib, home, persons, rng)
    weekday0 = rng.randint(0, 6)
    played = settle_share(lib, home, persons, plan, days, weekday0, key, routine_objects, rng)
    return HouseholdModel(lib, home, persons, plan, weekday0, routine_objects, key, days), played


def generate_household(lib: Library, seed: int, index: int, days: int, scenarios: Sequence[Any] = (),
                       total: int | None = None, key: str | None = None) -> Generated:
    model, (out_days, labels_seen, total_events, lines) = build_model(lib, seed, index, days, scenarios, total, key)
    home, persons, plan, weekday0, key = model.home, model.persons, model.plan, model.weekday0, model.key
    n_test = split_of(days)
    n_train = days - n_test
    nodes = sorted(home.nodes, key=lambda n: (n["kind"] == "home", n["id"]))
    for n in nodes:
        if not n["movable"] and n["kind"] == "furniture":
            n["room"] = home.room_of[n["id"]]
    ordered = sorted(total_events)
    meta = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "household": f"Household{key}",
        "source": {"generator": "initiative.data.generator", "library": lib.path.rsplit("/", 1)[-1],
                   "library_sha256": lib.sha256, "seed": seed, "index": index},
        "dt": DT, "day_start": DAY_START, "day_end": DAY_END, "num_ticks": NUM_TICKS,
        "days": {"train": list(out_days["train"]), "test": list(out_days["test"])},
        "home_id": HOME_ID,
        "nodes": nodes,
        "static_tree": [{"node": n["id"], "parent": home.static_parent[n["id"]]} for n in nodes if not n["movable"]],
        "initial_arrangement": [{"obj": o, "parent": p} for o, p in home.home_of.items()],
        "activities": labels_seen,
        "stats": {"days": {"train": n_train, "test": n_test},
                  "events_per_day": {"min": ordered[0], "median": ordered[len(ordered) // 2], "max": ordered[-1],
                                     "mean": round(sum(ordered) / len(ordered), 2), "total": sum(ordered)}},
        # For analysis only: the loader does not read this block, so no robot ever sees it.
        "generator": {"seed": seed, "index": index, "household_seed": household_seed(seed, index),
                      "weekday_of_day0": weekday0,
                      "persons": [{"repertoire": p.repertoire, "target_moves_per_day": round(p.target_moves, 1),
                                   "expected_moves_per_day": round(p.expected_moves, 1),
                                   "target_first_move_share": round(p.target_share, 4),
                                   "reuse_habit": round(p.reuse, 3),
                                   "day_shift_min": round(p.shift.get("breakfast", 0.0), 1)} for p in persons],
                      "scenarios": plan.records},
    }
    return Generated(key=key, meta=meta, days=out_days, lines=lines)

"""Start-up (issue 17): what a one-sign compile loads before it writes, as a user runs it.
`python -m azeec` and the `azeec` script take the same way in (azeec.cli.run), which
settles numpy's BLAS threads before numpy loads; a module a compile has no use for (and
that measurably costs a start) is not imported on its way."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
import importlib
import json
import os
import subprocess
import sys
import tomllib

import pytest

from azeec.base.records import declared, record, stored
from conftest import ROOT

# Runs `python -m azeec ARGS` in this interpreter and, as azeec ends the process, prints
# what it had loaded and the BLAS setting numpy started with.
PROBE = """
import json, os, runpy, sys
end = os._exit
def report(code):
    print(json.dumps({"code": code, "blas": os.environ.get("OPENBLAS_NUM_THREADS"),
                      "omp": os.environ.get("OMP_NUM_THREADS"), "modules": sorted(sys.modules)}), flush=True)
    end(code)
os._exit = report
sys.argv = ["azeec", *sys.argv[1:]]
try:
    runpy.run_module("azeec", run_name="__main__")
except SystemExit as exc:     # argparse's --version, --help and usage errors
    report(exc.code)
"""


def _run(tmp_path, *args, **env) -> dict:
    clean = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    done = subprocess.run([sys.executable, "-c", PROBE, *map(str, args)], capture_output=True, text=True,
                          timeout=120, env={**clean, **env}, cwd=tmp_path)
    return json.loads(done.stdout.splitlines()[-1])


def test_a_compile_loads_what_it_uses_and_no_more(tmp_path):
    src = tmp_path / "one.azee"
    src.write_text("big-threatening(hot())\n")
    assert _run(tmp_path, "compile", src, "-o", tmp_path / "one.glb")["code"] == 0   # a cold cache parses templates/
    seen = _run(tmp_path, "compile", src, "-o", tmp_path / "one.glb")
    assert seen["code"] == 0 and (tmp_path / "one.glb").stat().st_size > 100_000
    modules = set(seen["modules"])
    assert {"numpy", "azeec.compiler", "azeec.gltf.export", "azeec.data.suggestions"} <= modules
    # difflib: only a misspelt name needs it; pygltflib, matplotlib: tests and plots only;
    # multiprocessing: only -j with several files starts workers; lark: only the vertical
    # notation and what the quick reader does not take (a syntax error) need it; tomllib: the
    # shipped TOML tables come from the cache; tempfile (and random): output names its own;
    # shutil: the parser's help formatter sizes itself; string: only a diagnostic's wording;
    # hashlib and hmac (OpenSSL's libcrypto): the cache's hashes and tags are BLAKE2b's own
    assert not modules & {"difflib", "pygltflib", "matplotlib", "azeec.language.fmt", "azeec.view.server",
                          "multiprocessing", "concurrent.futures", "lark", "azeec.language.lalr", "tomllib",
                          "tempfile", "random", "shutil", "string", "hashlib", "hmac", "_hashlib"}


@pytest.mark.parametrize("text, code", [("big-threatening\n hot\n", 0), ("big-threatening(hot(),, )\n", 1)])
def test_lark_loads_for_the_vertical_notation_and_for_a_syntax_error(tmp_path, text, code):
    src = tmp_path / "one.azee"
    src.write_text(text)
    seen = _run(tmp_path, "compile", src, "-o", tmp_path / "one.glb")
    assert seen["code"] == code
    assert {"lark", "azeec.language.lalr"} <= set(seen["modules"])


@pytest.mark.parametrize("args, code", [(["--version"], 0), (["compile", "--help"], 0), ([], 2),
                                        (["compile", "--rest", "soon", "u.azee"], 2)])
def test_version_help_and_usage_errors_answer_without_loading_the_pipeline(tmp_path, args, code):
    """They need argparse only: the pipeline's imports were 110 ms of `azeec --version`."""
    seen = _run(tmp_path, *args)
    assert seen["code"] == code
    modules = set(seen["modules"])
    assert "azeec.cli.parser" in modules
    assert not modules & {"numpy", "lark", "azeec.compiler", "azeec.cli.commands", "azeec.pipeline.schedule"}


def test_python_starts_in_the_checkouts_venv_without_an_import_hook():
    """`make setup` installs azeec editable as a path in a .pth file: setuptools' import hook
    for a flat layout (its finder module, pathlib, importlib.util, urllib) cost every start of
    the venv 11 ms, `python -c pass` 21 ms against 10 ms."""
    probe = "import sys; started = sorted(sys.modules); import azeec, json; print(json.dumps([azeec.__file__, started]))"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60, cwd="/")
    where, started = json.loads(done.stdout)
    assert where == str(ROOT / "azeec" / "__init__.py")
    assert not [m for m in started if "editable" in m or m in ("pathlib", "importlib.util", "urllib.parse")]


# The data classes whose value equality something uses (a `==`, `in`, a dict key), and the
# classes of their fields; those whose repr is shown, with theirs; and those frozen: the
# results docs/architecture.md calls frozen, and the compared ones (a hash needs it). Every other class a compile loads is a plain data class,
# compared by identity, without a generated repr: Python 3.11 builds each generated method
# with exec (~65 us each), and the 89 classes on a compile's way had 505 of them, ~40 ms of
# a start; then 104 in 55 classes, of which a one-sign compile calls 28.
COMPARED = {"azeec.base.diagnostics.Span", "azeec.base.diagnostics.Diagnostic", "azeec.base.diagnostics.Label",
            "azeec.data.combine.Combine", "azeec.data.motions.MotionTemplate", "azeec.pipeline.score.Block",
            "azeec.data.constraints.MorphConstraint", "azeec.data.constraints.ManualConstraint",
            "azeec.data.constraints.Motion", "azeec.pipeline.ramps.Ramp", "azeec.pipeline.ramps.Envelope",
            "azeec.pipeline.ramps.Contribution"}
SHOWN = {"azeec.base.diagnostics.Span", "azeec.base.diagnostics.Diagnostic", "azeec.base.diagnostics.Label"}
FROZEN = (COMPARED - {"azeec.pipeline.ramps.Ramp", "azeec.pipeline.ramps.Envelope", "azeec.pipeline.ramps.Contribution"}
          | {"azeec.compiler.Options", "azeec.compiler.Result", "azeec.pipeline.schedule.Timeline",
             "azeec.gltf.avatar.Avatar"})
# The classes of what the cache holds, which a compile reads back with pickle (no __init__):
# their __init__ is made on first use even when frozen (azeec.base.records.stored).
STORED_IN = ("azeec.data.nodes.", "azeec.data.plan.", "azeec.data.profiles.", "azeec.data.morphset.",
             "azeec.data.library.", "azeec.data.combine.", "azeec.data.constraints.")
STORED = {"azeec.data.motions.MotionTemplate", "azeec.pipeline.joints.JointTable"}
MADE_AT_IMPORT = {"azeec.data.constraints.Motion"}   # score.STILL is one
# dataclass's own defaults, which a record's declared parameters are read against.
DATACLASS = {"init": True, "repr": True, "eq": True, "order": False, "unsafe_hash": False, "frozen": False}


def test_the_data_classes_a_compile_loads_make_only_the_methods_it_uses_and_on_use(tmp_path):
    """A record (azeec.base.records) makes each method dataclass writes on its first call, but a
    frozen one's __init__ at import (unless it is stored); every data class a compile loads is one."""
    src = tmp_path / "one.azee"
    src.write_text("big-threatening(hot())\n")
    seen = _run(tmp_path, "compile", src, "-o", tmp_path / "one.glb")
    assert seen["code"] == 0
    classes = {f"{m}.{name}": c for m in seen["modules"] if m.startswith("azeec")
               for name, c in vars(importlib.import_module(m)).items()
               if dataclasses.is_dataclass(c) and isinstance(c, type) and c.__module__ == m}
    assert len(classes) > 50 and COMPARED | SHOWN | FROZEN <= set(classes)
    records = {name for name, c in classes.items() if "__record__" in vars(c)}
    assert records == set(classes)      # every data class a compile loads
    params = {name: {**DATACLASS, **declared(c)} for name, c in classes.items()}
    made = {kind: {name for name, p in params.items() if p[kind]} for kind in ("eq", "repr", "frozen")}
    assert made == {"eq": COMPARED, "repr": SHOWN, "frozen": FROZEN}
    stored_classes = {name for name in classes if name.startswith(STORED_IN)} - MADE_AT_IMPORT | STORED
    on_use = {name for name, c in classes.items() if not c.__dataclass_params__.init}
    assert on_use == {name for name in records if not params[name]["frozen"]} | stored_classes
    assert len(stored_classes) > 30 and len(on_use) > 60


@stored(frozen=True)
class StoredFrozen:
    a: int
    b: tuple = ()


@dataclass(eq=False)
class Plain:
    a: int
    b: str = "b"
    c: dict = field(default_factory=dict)
    d: int = field(default=0, init=False)

    def __post_init__(self):
        self.d = self.a * 2


@stored(eq=False)
class StoredPlain:
    a: int
    b: str = "b"
    c: dict = field(default_factory=dict)
    d: int = field(default=0, init=False)

    def __post_init__(self):
        self.d = self.a * 2


@dataclass(eq=False)
class Derived(Plain):
    e: float = 1.0


@stored(eq=False)
class StoredDerived(StoredPlain):
    e: float = 1.0


@pytest.mark.parametrize("args, kwargs", [((1,), {}), ((1, "x"), {"c": {"k": 1}}), ((), {"a": 3, "b": "y"})])
def test_a_stored_class_is_built_as_its_data_class_twin(args, kwargs):
    """@stored makes dataclass's own __init__, on the first call: positional and named
    arguments, defaults, factories (a new one each time), init=False fields, __post_init__,
    frozen, fields of a base class; the same errors."""
    for twin, stored_class in ((Plain, StoredPlain), (Derived, StoredDerived)):
        made, expected = stored_class(*args, **kwargs), twin(*args, **kwargs)
        assert vars(made) == vars(expected) and stored_class(1).c is not stored_class(1).c
        assert stored_class.__init__.__qualname__ == f"{stored_class.__qualname__}.__init__"
    assert vars(StoredDerived(1, e=2.0)) == vars(Derived(1, e=2.0))
    frozen = StoredFrozen(1)
    with pytest.raises(dataclasses.FrozenInstanceError):
        frozen.a = 2
    assert (frozen.a, frozen.b) == (1, ()) and frozen == StoredFrozen(1) and hash(frozen) == hash(StoredFrozen(1))
    for broken in ((), (1, 2, 3, 4)):
        with pytest.raises(TypeError) as theirs:
            Plain(*broken)
        with pytest.raises(TypeError) as mine:
            StoredPlain(*broken)
        assert str(mine.value).split("(")[-1] == str(theirs.value).split("(")[-1]
    assert dataclasses.replace(StoredPlain(1), b="z").b == "z"


@pytest.mark.parametrize("params", [{}, {"frozen": True}, {"order": True, "frozen": True, "slots": True},
                                    {"slots": True, "repr": False}, {"eq": False, "repr": False}, {"unsafe_hash": True},
                                    {"frozen": True, "eq": False}])
def test_a_record_is_its_data_class_twin(params):
    """A record's methods, made on first use, are dataclass's: equality, hash (or none),
    repr, order, frozen fields, replace, pickle, copy, fields, slots."""
    import copy
    import pickle
    made = {}
    for make in (dataclass, record, stored):
        @make(**params)
        class Point:
            """A point."""
            x: int
            y: int = 0
            tags: list = field(default_factory=list, compare=False, repr=False)
        Point.__qualname__ = Point.__name__ = f"Point_{make.__name__}"
        globals()[Point.__name__] = Point     # so that pickle finds it
        made[make] = Point
    for kind, Point in made.items():
        twin = made[dataclass]
        a, b, c = Point(1, 2), Point(1, 2), Point(2)
        assert (a == b, a == c, a != c, a == 1) == (twin(1, 2) == twin(1, 2), twin(1, 2) == twin(2),
                                                  twin(1, 2) != twin(2), twin(1, 2) == 1)
        assert (Point.__hash__ is None) == (twin.__hash__ is None)
        if twin.__hash__ is not None and params.get("eq", True):
            assert hash(a) == hash(b) == hash(twin(1, 2))
        if params.get("repr", True):
            assert repr(a).replace(Point.__name__, "P") == repr(twin(1, 2)).replace(twin.__name__, "P")
        if params.get("order"):
            assert sorted([c, a]) == [a, c] and a <= b < c and c > a >= b
        else:
            with pytest.raises(TypeError):
                a < c
        if params.get("frozen"):
            with pytest.raises(dataclasses.FrozenInstanceError):
                a.x = 3
        else:
            a.x = 3
            assert a.x == 3
        assert dataclasses.replace(c, y=5).y == 5 and dataclasses.astuple(c) == (2, 0, [])
        for back in (pickle.loads(pickle.dumps(c)), copy.copy(c)):
            assert type(back) is Point and dataclasses.astuple(back) == (2, 0, [])
        assert c.tags is not Point(2).tags
        assert [f.name for f in dataclasses.fields(Point)] == ["x", "y", "tags"] and Point.__match_args__ == ("x", "y", "tags")
        assert hasattr(Point, "__slots__") == bool(params.get("slots"))
        if kind is not dataclass:
            assert declared(Point) == params


@pytest.mark.parametrize("params", [{"frozen": True}, {}, {"unsafe_hash": True}])
def test_a_record_with_its_own_equality_hashes_as_its_data_class_twin(params):
    """A class body that defines __eq__ has Python set __hash__ to None; dataclass takes that
    as no hash of the class's own (and, frozen, writes one), and so does a record."""
    made = {}
    for make in (dataclass, record, stored):
        @make(**params)
        class Named:
            """A name, compared without case."""
            name: str

            def __eq__(self, other):
                return self.name.lower() == other.name.lower()
        made[make] = Named
    twin = made[dataclass]
    for Named in made.values():
        assert Named("a") == Named("A")
        assert (Named.__hash__ is None) == (twin.__hash__ is None)
        if twin.__hash__ is not None:
            assert hash(Named("a")) == hash(twin("a"))


def test_a_record_asks_for_equality_where_it_is_ordered_as_dataclass_does():
    for make in (dataclass, record, stored):
        with pytest.raises(ValueError, match="eq must be true if order is true"):
            @make(order=True, eq=False)
            class Point:
                x: int


def test_a_misspelt_name_loads_difflib_for_its_hint(tmp_path):
    src = tmp_path / "one.azee"
    src.write_text("big-threatening(hotx())\n")
    seen = _run(tmp_path, "check", src)
    assert seen["code"] == 0 and "difflib" in seen["modules"]


def test_python_m_azeec_starts_numpy_with_one_blas_thread_unless_the_user_chose(tmp_path):
    src = tmp_path / "one.azee"
    src.write_text("hot()\n")
    seen = _run(tmp_path, "check", src)
    assert seen["code"] == 0 and "numpy" in seen["modules"] and (seen["blas"], seen["omp"]) == ("1", "1")
    seen = _run(tmp_path, "check", src, OPENBLAS_NUM_THREADS="3")
    assert (seen["blas"], seen["omp"]) == ("3", "1")


def test_the_azeec_script_is_the_same_entry_point():
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text("utf-8"))["project"]["scripts"]
    assert scripts == {"azeec": "azeec.cli:run"}
    assert (ROOT / "azeec" / "__main__.py").read_text("utf-8").split() == ["from", "azeec.cli", "import", "run", "run()"]


def test_the_built_in_bust_passes_every_check_a_users_avatar_gets():
    """load_avatar leaves the checks out for the bust azeec ships; they would find nothing."""
    from azeec.gltf import container, safety
    from azeec.gltf.avatar import builtin_avatar_bytes, load_avatar
    raw = builtin_avatar_bytes()
    gltf, chunk = container.split(raw, "bust")
    assert container.glb_problems(raw, "bust") == [] and len(gltf["accessors"]) > 100
    assert safety.check_schema(gltf, "bust") == [] and safety.check_uris(gltf, "bust") == []
    assert safety.check_ranges(gltf, safety.declared_sizes(gltf, chunk), "bust") == []
    bust = load_avatar()
    assert safety.check_ranges(bust.gltf, [len(bust.blob)], "bust") == [] and len(bust.targets) >= 1


# Runs `python -m azeec ARGS` and prints how many texts were compiled as code on the way
# (a method dataclass writes is compiled from its text; exec of a text compiles it in C,
# `records` calls compile).
COMPILES = """
import builtins, os, runpy, sys
texts = []
real = builtins.compile
def counted(source, filename, *args, **kwargs):
    if filename == "<string>":
        texts.append(source)
    return real(source, filename, *args, **kwargs)
builtins.compile = counted
end = os._exit
os._exit = lambda code: (os.write(1, f"{code} {len(texts)}\\n".encode()), end(code))   # one write: workers too
sys.argv = ["azeec", *sys.argv[1:]]
runpy.run_module("azeec", run_name="__main__")
"""


def test_the_methods_dataclass_writes_for_records_are_compiled_once_and_kept(tmp_path):
    """A first compile with an empty cache compiles the record methods it makes (and keeps the
    code in the cache); a second one compiles none and writes the same bytes; without a cache
    each run compiles them again."""
    src = tmp_path / "one.azee"
    src.write_text("big-threatening(hot())\n")
    env = {k: v for k, v in os.environ.items() if k != "AZEEC_NO_CACHE"}

    def compiles(out, **extra):
        done = subprocess.run([sys.executable, "-c", COMPILES, "compile", str(src), "-o", str(out), "-q"],
                              capture_output=True, text=True, timeout=120, cwd=tmp_path,
                              env={**env, "AZEEC_CACHE_DIR": str(tmp_path / "cache"), **extra})
        code, count = map(int, done.stdout.split())
        assert code == 0, done.stderr
        return count
    first = compiles(tmp_path / "first.glb")
    assert first > 30 and any(p.name.startswith("records-") for p in (tmp_path / "cache").iterdir())
    assert compiles(tmp_path / "second.glb") == 0
    assert compiles(tmp_path / "uncached.glb", AZEEC_NO_CACHE="1") == first
    assert (tmp_path / "first.glb").read_bytes() == (tmp_path / "second.glb").read_bytes() \
        == (tmp_path / "uncached.glb").read_bytes()


def test_the_methods_compiled_in_workers_are_kept_too(tmp_path):
    """A `-j 2` run's workers make the methods the parent never makes (each record's on first
    use) and keep them beside the parent's: after one cold `-j 2` run, neither a one-file run
    nor another `-j 2` run compiles any."""
    for name, text in (("a", "big-threatening(hot())\n"), ("b", "with-chaos(hot())\n")):
        (tmp_path / f"{name}.azee").write_text(text)
    env = {k: v for k, v in os.environ.items() if k != "AZEEC_NO_CACHE"}

    def compiles(*args) -> list[int]:
        """Texts compiled by each process (the workers print theirs too, counted from the fork)."""
        done = subprocess.run([sys.executable, "-c", COMPILES, "compile", *args, "-q"], capture_output=True,
                              text=True, timeout=120, cwd=tmp_path,
                              env={**env, "AZEEC_CACHE_DIR": str(tmp_path / "cache")})
        lines = [tuple(map(int, line.split())) for line in done.stdout.splitlines()]
        assert done.returncode == 0 and all(code == 0 for code, _ in lines), done.stderr
        return [count for _, count in lines]
    cold = compiles("a.azee", "b.azee", "-d", ".", "-j", "2")
    assert len(cold) == 3 and max(cold) > 30
    assert compiles("a.azee", "-o", "one.glb") == [0]
    assert compiles("a.azee", "b.azee", "-d", ".", "-j", "2") == [0, 0, 0]


def test_making_a_record_leaves_dataclasses_as_it_was():
    @record(eq=False)
    class Made:
        a: int
        b: list = field(default_factory=list)
    assert Made(1).b == [] and "exec" not in vars(dataclasses)
    with pytest.raises(ValueError, match="mutable default"):   # raised as dataclass makes it
        @record
        class Broken:
            a: list = []
    assert "exec" not in vars(dataclasses)


def test_a_plain_data_class_made_while_a_record_is_made_is_dataclass_own():
    """dataclasses' exec points at records' while a record is made; another thread's plain
    data class made meanwhile is compiled as dataclass compiles it (no `from __future__`
    of records.py: real annotations), and making a record holds no lock across the class's
    own code (its __init_subclass__ may wait for another thread that makes a record)."""
    import threading

    def plain():
        @dataclass(order=True)
        class P:
            a: int
            b: list = field(default_factory=list)
        return P
    twin = plain()
    made, started, go_on = {}, threading.Event(), threading.Event()

    class Waits:
        made = 0

        def __init_subclass__(cls, **kwargs):
            super().__init_subclass__(**kwargs)
            Waits.made += 1
            if Waits.made == 2:     # the class again, as dataclass makes a slotted class anew
                started.set()
                assert go_on.wait(10)

    def other():
        assert started.wait(10)
        made["plain"] = plain()

        @record(eq=False)
        class Other:
            x: int
        made["record"] = Other(1)
        go_on.set()
    thread = threading.Thread(target=other)
    thread.start()

    @record(slots=True, eq=False)
    class Slotted(Waits):
        y: int
    thread.join(10)
    assert not thread.is_alive() and Slotted(2).y == 2 and made["record"].x == 1
    assert made["plain"].__init__.__annotations__ == twin.__init__.__annotations__ == {"a": "int", "b": "list",
                                                                                     "return": None}
    assert made["plain"].__init__.__code__.co_flags == twin.__init__.__code__.co_flags
    assert "exec" not in vars(dataclasses)

"""azeec's on-disk cache (docs/cache.md): one key scheme, entries used only for the same
inputs, the same bytes with or without it, and this test session's own folder."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

import conftest
from azeec.base import cache


def test_an_entry_is_named_by_its_kind_and_every_input():
    name = cache.entry("library", [("templates/a.azee", "x(y)"), ("templates/b.azee", "")])
    kind, digest = name.rsplit("-", 1)
    assert kind == "library" and len(digest) == 32 and digest.isalnum()
    assert name == cache.entry("library", [("templates/a.azee", "x(y)"), ("templates/b.azee", "")])
    others = [cache.entry("library", [("templates/a.azee", "x(y) "), ("templates/b.azee", "")]),   # a text
              cache.entry("library", [("templates/c.azee", "x(y)"), ("templates/b.azee", "")]),    # a label
              cache.entry("library", [("templates/a.azee", "x(y)")]),                              # one fewer
              cache.entry("profiles", [("templates/a.azee", "x(y)"), ("templates/b.azee", "")]),   # the kind
              cache.entry("library", [("templates/a.azeex(y)", ""), ("templates/b.azee", "")])]    # the boundary
    assert len({name, *others}) == 1 + len(others)


def test_cached_returns_the_stored_value_only_for_the_same_inputs(tmp_path, monkeypatch):
    monkeypatch.setenv("AZEEC_CACHE_DIR", str(tmp_path / "c"))
    built = []

    def build(value):
        return lambda: built.append(value) or {"value": value}
    assert cache.cached("probe", [("in", "1")], build(1), dict) == {"value": 1}
    assert cache.cached("probe", [("in", "1")], build(2), dict) == {"value": 1}       # read back
    assert cache.cached("probe", [("in", "2")], build(3), dict) == {"value": 3}       # other inputs: built
    assert built == [1, 3]
    assert len(list((tmp_path / "c").glob("probe-*.pickle"))) == 2                   # both inputs kept
    assert cache.cached("probe", [("in", "2")], build(4), list) == {"value": 4}       # not of the type: built
    monkeypatch.setenv("AZEEC_NO_CACHE", "1")
    assert cache.cached("probe", [("in", "2")], build(5), dict) == {"value": 5}       # off: always built
    assert cache.folder() is None
    assert built == [1, 3, 4, 5]


def test_the_cache_keeps_the_last_entries_written_of_each_kind(tmp_path, monkeypatch):
    """Two inputs used in turn (two avatars' plans, two Pythons, two checkouts) are each built
    once; past KEPT_PER_KIND entries of a kind the earliest written go, other kinds stay."""
    monkeypatch.setenv("AZEEC_CACHE_DIR", str(tmp_path / "c"))
    built = []

    def get(kind, value):
        return cache.cached(kind, [("in", str(value))], lambda: built.append((kind, value)) or [value], list)
    for _ in range(3):
        assert get("probe", "a") == ["a"] and get("probe", "b") == ["b"]
    assert built == [("probe", "a"), ("probe", "b")]
    get("other", 0)
    for value in range(KEPT := cache.KEPT_PER_KIND):
        get("probe", value)
        os.utime(next((tmp_path / "c").glob(f"{cache.entry('probe', [('in', str(value))])}.pickle")),
                 ns=(0, (10 + value) * 10**18))           # written in this order, whatever the clock's grain
    names = {p.name for p in (tmp_path / "c").glob("probe-*.pickle")}
    assert names == {f"{cache.entry('probe', [('in', str(v))])}.pickle" for v in range(KEPT)}
    (tmp_path / "c" / "probe-0123abcd.lark").write_text("tables as azeec 0.2.0 kept them")
    get("probe", "new")
    assert not list((tmp_path / "c").glob("probe-*.lark")) and len(list((tmp_path / "c").glob("probe-*.pickle"))) == KEPT
    assert get("other", 0) == [0] and built.count(("other", 0)) == 1


def test_update_adds_to_an_entry_one_process_at_a_time(tmp_path, monkeypatch):
    """Processes that each add to one entry at once (as a `-j` run's workers add the record
    code they compiled) lose none of each other's additions."""
    script = (
        "import sys\n"
        "from azeec.base import cache\n"
        "for i in range(25):\n"
        "    cache.update('probe-0123abcd', lambda v: (v if isinstance(v, list) else []) + [(sys.argv[1], i)])\n")
    env = {k: v for k, v in os.environ.items() if k != "AZEEC_NO_CACHE"} | {"AZEEC_CACHE_DIR": str(tmp_path / "c")}
    procs = [subprocess.Popen([sys.executable, "-c", script, str(n)], env=env) for n in range(4)]
    assert [p.wait(timeout=120) for p in procs] == [0, 0, 0, 0]
    monkeypatch.setenv("AZEEC_CACHE_DIR", str(tmp_path / "c"))
    added = cache.load("probe-0123abcd")
    assert sorted(added) == sorted((str(n), i) for n in range(4) for i in range(25))
    assert oct((tmp_path / "c" / "lock").stat().st_mode & 0o777) == "0o600"


def test_this_test_session_has_a_cache_of_its_own(compile_azee):
    if conftest.SESSION_CACHE is None:     # the developer chose one (AZEEC_CACHE_DIR): it is kept
        assert os.environ["AZEEC_CACHE_DIR"] and cache.folder() == cache.Path(os.environ["AZEEC_CACHE_DIR"])
        return
    assert cache.folder() == conftest.SESSION_CACHE
    assert compile_azee("big-threatening(hot())\n").code == 0
    kinds = {p.name.rsplit("-", 1)[0] for p in conftest.SESSION_CACHE.iterdir() if p.suffix in (".pickle", ".lark")}
    # a functional utterance is read without lark (language/reader.py): no grammar-functional entry
    assert {"library", "morphset-azee94", "plan", "joints", "bust"} <= kinds


def test_the_same_bytes_with_and_without_the_cache(tmp_path):
    src = tmp_path / "u.azee"
    src.write_text("big-threatening(no-worries(hot()))\nwith-chaos(continuously(hot()))\n", encoding="utf-8")
    outputs = {}
    for run, extra in (("cold", {"AZEEC_CACHE_DIR": str(tmp_path / "c")}), ("warm", {"AZEEC_CACHE_DIR": str(tmp_path / "c")}),
                       ("off", {"AZEEC_NO_CACHE": "1"})):
        out = tmp_path / f"{run}.glb"
        done = subprocess.run([sys.executable, "-m", "azeec", "compile", str(src), "-o", str(out), "--emit-score",
                               str(tmp_path / f"{run}.json")], env=dict(os.environ, **extra),
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        outputs[run] = (out.read_bytes(), (tmp_path / f"{run}.json").read_bytes(), done.stderr)
    assert len(list((tmp_path / "c").glob("*.pickle"))) >= 3      # library, morph set, plan
    assert outputs["cold"] == outputs["warm"] == outputs["off"]
    assert len(outputs["cold"][0]) > 1000


def test_the_cached_bust_is_the_bust_its_file_holds(tmp_path, monkeypatch):
    """The built-in bust read back from the cache (its JSON, targets and expressions) and its
    BIN chunk alone: the same Avatar as decoding the whole file, before and after the entry
    exists; another size or modification time of the file is another entry."""
    import shutil
    from azeec.gltf import avatar as avatars
    monkeypatch.setenv("AZEEC_CACHE_DIR", str(tmp_path / "c"))
    whole = avatars._avatar(avatars.builtin_avatar_bytes(), None)

    def fields(a):
        return a.gltf, bytes(a.blob), [(t.node, t.mesh, t.names) for t in a.targets], a.source, a.expressions
    first = avatars.builtin_avatar()
    with monkeypatch.context() as read_back:       # the entry exists: the file is not decoded again
        for name in ("_read", "_avatar", "builtin_avatar_bytes"):
            read_back.setattr(avatars, name, lambda *args: pytest.fail("the bust was decoded again"))
        second = avatars.builtin_avatar()
    assert fields(first) == fields(second) == fields(whole) and len(whole.blob) > 1_000_000
    assert len(whole.gltf["accessors"]) > 100 and len(whole.targets[0].names) >= 94
    assert [p.name.split("-")[0] for p in (tmp_path / "c").glob("bust-*.pickle")] == ["bust"]
    entry = next((tmp_path / "c").glob("bust-*.pickle")).name
    copy = tmp_path / "avatars"
    copy.mkdir()
    shutil.copy(avatars.data("avatars") / avatars.BUILTIN, copy / avatars.BUILTIN)
    os.utime(copy / avatars.BUILTIN, ns=(0, 10**18))
    monkeypatch.setattr(avatars, "data", lambda folder: copy)
    assert fields(avatars.builtin_avatar()) == fields(whole)
    entries = {p.name for p in (tmp_path / "c").glob("bust-*.pickle")}
    assert entry in entries and len(entries) == 2                                     # built anew for the new time


@pytest.mark.parametrize("damage", ["cut after the JSON chunk", "cut inside the BIN chunk", "a wrong length"])
def test_a_damaged_built_in_bust_is_an_error_not_a_broken_file(tmp_path, monkeypatch, damage):
    """The bust's entry is built with the checks a GLB always gets (E503), so a damaged copy
    is refused as it was before the entry existed, and nothing is cached for it."""
    import struct
    from azeec.base.diagnostics import CompileError
    from azeec.gltf import avatar as avatars
    monkeypatch.setenv("AZEEC_CACHE_DIR", str(tmp_path / "c"))
    raw = avatars.builtin_avatar_bytes()
    json_length, = struct.unpack_from("<I", raw, 12)
    broken = {"cut after the JSON chunk": raw[:20 + json_length], "cut inside the BIN chunk": raw[:-1000],
              "a wrong length": raw[:8] + struct.pack("<I", len(raw) + 4) + raw[12:]}[damage]
    (tmp_path / avatars.BUILTIN).write_bytes(broken)
    monkeypatch.setattr(avatars, "data", lambda folder: tmp_path)
    for _ in range(2):
        with pytest.raises(CompileError) as raised:
            avatars.builtin_avatar()
        assert [d.code for d in raised.value.diagnostics] == ["E503"]
    assert not list((tmp_path / "c").glob("bust-*.pickle"))


def test_the_code_stamp_changes_with_any_edit_of_a_module(tmp_path):
    """The key's stamp of azeec's own code: the same for the same files, another after an
    edit (even one that keeps the size), a new module or a removed one; bytecode and other
    files do not count."""
    package = tmp_path / "azeec"
    (package / "data" / "__pycache__").mkdir(parents=True)
    (package / "__init__.py").write_text("x = 1\n")
    (package / "data" / "nodes.py").write_text("class Node: pass\n")
    stamp = cache.code_stamp(str(package))
    assert stamp == cache.code_stamp(str(package))
    (package / "data" / "__pycache__" / "nodes.cpython-311.pyc").write_bytes(b"\0" * 40)
    (package / "data" / "notes.txt").write_text("not code\n")
    assert cache.code_stamp(str(package)) == stamp
    before = os.stat(package / "data" / "nodes.py").st_mtime_ns
    (package / "data" / "nodes.py").write_text("class Edge: pass\n")       # the same size
    os.utime(package / "data" / "nodes.py", ns=(before + 10**6, before + 10**6))
    edited = cache.code_stamp(str(package))
    (package / "data" / "plan.py").write_text("")
    added = cache.code_stamp(str(package))
    (package / "data" / "plan.py").unlink()
    assert len({stamp, edited, added}) == 3 and cache.code_stamp(str(package)) == edited
    assert len(cache._code_stamp()) == 32


def test_the_cached_rules_are_read_one_by_one_when_asked_for():
    """The library's entry holds each built-in rule as a pickle of its own (data.library.Rules):
    read back, a rule is unpickled when first asked for, and the mapping is the rules' dict."""
    import pickle
    from azeec.data.library import Rules, _parse_builtin, _builtin_texts, _without_trees
    built = _without_trees(_parse_builtin(_builtin_texts())).rules
    back = pickle.loads(pickle.dumps(built))
    assert isinstance(back, Rules) and list(back) == list(built) and len(back) == len(built) > 40
    assert "big-threatening" in back and "no-such-rule" not in back and back._read == {}
    rule = back["big-threatening"]
    assert back["big-threatening"] is rule and list(back._read) == ["big-threatening"]
    assert pickle.dumps(rule) == pickle.dumps(built["big-threatening"])
    assert pickle.loads(pickle.dumps(back))._pickled == back._pickled    # read again as it was stored
    with pytest.raises(KeyError):
        back["no-such-rule"]
    assert [r.name for r in back.values()] == list(built)

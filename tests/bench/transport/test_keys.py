"""Key expressions: the documented layout, name validation, bench isolation."""

import pytest
import zenoh

from bench.transport import keys


def test_layout_matches_docs():
    # The layout of docs/topics.md, written out.
    assert keys.stream("default", "platform", "casing") == "cmfm/default/platform/casing"
    assert keys.status("default", "meter") == "cmfm/default/meter/status"
    assert keys.command("default", "meter", "start") == "cmfm/default/meter/cmd/start"
    assert keys.commands("default", "meter") == "cmfm/default/meter/cmd/*"
    assert keys.alive("default", "estimator") == "cmfm/default/estimator/alive"
    assert keys.all_alive("b1") == "cmfm/b1/*/alive"
    assert keys.all_commands("b1", "shutdown") == "cmfm/b1/*/cmd/shutdown"
    assert keys.all_status("b1") == "cmfm/b1/*/status"
    assert keys.everything("b1") == "cmfm/b1/**"


@pytest.mark.parametrize("key, parts", [
    ("cmfm/b/meter/sensors", keys.KeyParts("b", "meter", "stream", "sensors")),
    ("cmfm/b/meter/status", keys.KeyParts("b", "meter", "status")),
    ("cmfm/b/meter/alive", keys.KeyParts("b", "meter", "alive")),
    ("cmfm/b/meter/cmd/start", keys.KeyParts("b", "meter", "cmd", "start")),
])
def test_parse(key, parts):
    assert keys.parse(key) == parts


@pytest.mark.parametrize("key", ["cmfm/b/meter", "other/b/m/s", "cmfm/b/m/a/b", "cmfm/b/m/cmd/*", "cmfm/*/m/s"])
def test_parse_rejects(key):
    with pytest.raises(ValueError, match="key|name"):
        keys.parse(key)


@pytest.mark.parametrize("name", ["", "a/b", "a*", "a$b", "a#", "a?", "a b", "a\tb", "@admin"])
def test_bad_names_rejected(name):
    with pytest.raises(ValueError, match="bench name"):
        keys.stream(name, "meter", "sensors")
    with pytest.raises(ValueError, match="node name"):
        keys.alive("default", name)


@pytest.mark.parametrize("name", ["alive", "status", "cmd"])
def test_reserved_stream_names(name):
    with pytest.raises(ValueError, match="reserved"):
        keys.stream("default", "meter", name)


def test_benches_do_not_intersect():
    a, b = zenoh.KeyExpr(keys.everything("bench-a")), zenoh.KeyExpr(keys.everything("bench-b"))
    assert not a.intersects(b)
    assert a.intersects(zenoh.KeyExpr(keys.stream("bench-a", "meter", "sensors")))
    assert not a.intersects(zenoh.KeyExpr(keys.stream("bench-b", "meter", "sensors")))
    # A bench whose name extends another's is still separate.
    assert not a.intersects(zenoh.KeyExpr(keys.stream("bench-a2", "meter", "sensors")))


def test_bench_of():
    assert keys.bench_of("cmfm/b1/**") == "b1"
    assert keys.bench_of("cmfm/*/meter/sensors") is None
    assert keys.bench_of("elsewhere/b1") is None

"""Zenoh session configuration: safe defaults, rendezvous endpoint, overrides, config file."""

import dataclasses
import json
import zlib

import pytest

from bench.config import ConfigError, build, load_config
from bench.transport.session import TransportParams, rendezvous_endpoint, session_config


@pytest.fixture(scope="module")
def params():
    return TransportParams()


def _get(conf, key):
    return json.loads(conf.get_json(key))


def test_defaults_build_from_config(params):
    assert params == build(TransportParams, load_config()["transport"], "transport")
    assert params.node_mode == "client" and params.lease_ms == 10000 and params.shared_memory is False


def test_rendezvous_derived_from_bench_name(params):
    ep = rendezvous_endpoint(params, "default")
    port = params.rendezvous_base_port + zlib.crc32(b"default") % params.rendezvous_port_span
    assert ep == f"tcp/127.0.0.1:{port}"
    assert rendezvous_endpoint(params, "other") != ep
    fixed = dataclasses.replace(params, rendezvous="tcp/10.0.0.5:7447")
    assert rendezvous_endpoint(fixed, "default") == "tcp/10.0.0.5:7447"
    with pytest.raises(ValueError, match="bench name"):
        rendezvous_endpoint(params, "a/b")


def test_client_defaults(params):
    conf = session_config(params, "b1")
    assert _get(conf, "mode") == "client"
    assert _get(conf, "connect/endpoints") == [rendezvous_endpoint(params, "b1")]
    assert _get(conf, "listen/endpoints") == []
    assert _get(conf, "scouting/multicast/enabled") is False
    assert _get(conf, "transport/link/tx/lease") == 10000
    assert _get(conf, "transport/shared_memory/enabled") is False
    assert _get(conf, "connect/timeout_ms") == params.connect_timeout_ms


def test_data_path_sessions_take_shared_memory_without_the_implicit_pool(params):
    for mode in ("client", "router"):
        conf = session_config(params, "b1", mode=mode, data_path=True)
        assert _get(conf, "transport/shared_memory/enabled") is True
        assert _get(conf, "transport/shared_memory/transport_optimization/enabled") is False
    off = session_config(dataclasses.replace(params, data_shared_memory=False), "b1", data_path=True)
    assert _get(off, "transport/shared_memory/enabled") is False
    with pytest.raises(ValueError, match="data_shared_memory"):
        dataclasses.replace(params, data_shared_memory="yes")


def test_peer_and_router_listen_on_loopback_only(params):
    peer = session_config(params, "b1", mode="peer")
    assert _get(peer, "listen/endpoints") == ["tcp/127.0.0.1:0"]
    assert _get(peer, "connect/endpoints") == [rendezvous_endpoint(params, "b1")]
    r = session_config(params, "b1", mode="router")
    assert _get(r, "listen/endpoints") == [rendezvous_endpoint(params, "b1")]
    assert _get(r, "connect/endpoints") == []


def test_overrides_and_config_file(params, tmp_path):
    conf = session_config(params, "b1", connect=["tcp/192.168.1.2:17500"], listen=["tcp/192.168.1.3:0"])
    assert _get(conf, "connect/endpoints") == ["tcp/192.168.1.2:17500"]
    assert _get(conf, "listen/endpoints") == ["tcp/192.168.1.3:0"]
    path = tmp_path / "zenoh.json5"
    path.write_text('{ // a JSON5 file\n  connect: { endpoints: ["tcp/192.168.1.2:17500"] },\n'
                    '  scouting: { multicast: { enabled: false } },\n  transport: { link: { tx: { lease: 3000 } } },\n}\n')
    conf = session_config(params, "b1", config_file=path)
    assert _get(conf, "mode") == "client"
    assert _get(conf, "transport/link/tx/lease") == 3000  # the file wins
    assert _get(conf, "connect/endpoints") == ["tcp/192.168.1.2:17500"]
    with pytest.raises(ValueError, match="does not exist"):
        session_config(params, "b1", config_file=tmp_path / "missing.json5")
    with pytest.raises(ValueError, match="mode"):
        session_config(params, "b1", mode="bridge")


@pytest.mark.parametrize("field, value, named", [
    ("lease_ms", 0, "lease_ms"), ("node_mode", "router", "node_mode"), ("listen", ["127.0.0.1"], "listen"),
    ("rendezvous", "localhost:7447", "rendezvous"), ("stop_grace_s", -1.0, "stop_grace_s"),
    ("zenoh_log", "loud", "zenoh_log"), ("rendezvous_base_port", 65000, "rendezvous ports"),
])
def test_invalid_params_named(field, value, named):
    table = {**load_config()["transport"], field: value}
    with pytest.raises(ConfigError, match=named):
        build(TransportParams, table, "transport")

"""Shards read with the official `mcap` reader and its protobuf decoder, no tgrasp code.

The decoder builds its message classes from the FileDescriptorSet embedded in the
shard, so this checks that the files are self-describing; every field of both record
kinds is decoded and checked for physical sense.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
from pathlib import Path

import pytest
from conftest import ROOT
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

CONFIG = """
seed = 3
samples = 80
unit_samples = 40
commit_samples = 10
uses_per_grasp = 3

[[objects]]
path = "builtin:mug"

[[objects]]
path = "builtin:chess_pawn"
"""

GRASP_FIELDS = [
    "object", "sample_index", "x", "pregrasp", "spread", "status", "dofs", "palm",
    "contacts", "epsilon", "epsilon_status", "hull_volume", "torque_normaliser_m",
    "force_closure", "e_h", "e_h_status", "inertia_kg_m2", "viable",
]
USE_FIELDS = [
    "sample_index", "use_index", "point", "normal", "e_i", "e_i_status", "u_tau",
    "u_tau_status", "delta", "u_g", "scores",
]


def tg_gen() -> Path:
    """The tg-gen binary: $TGRASP_TG_GEN, else the release or debug build."""
    env = os.environ.get("TGRASP_TG_GEN")
    candidates = [Path(env)] if env else []
    candidates += [ROOT / "target" / "release" / "tg-gen", ROOT / "target" / "debug" / "tg-gen"]
    for c in candidates:
        if c.is_file():
            return c
    raise FileNotFoundError("build tg-gen first (cargo build --release -p tg-gen)")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    base = tmp_path_factory.mktemp("gen")
    cfg = base / "run.toml"
    cfg.write_text(CONFIG)
    out = base / "run"
    subprocess.run(
        [str(tg_gen()), "generate", "--config", str(cfg), "--out", str(out), "--workers", "2"],
        check=True,
        capture_output=True,
    )
    subprocess.run([str(tg_gen()), "merge", str(out)], check=True, capture_output=True)
    return out


def read_all(path: Path) -> tuple[dict, list]:
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()], validate_crcs=True)
        summary = reader.get_summary()
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        msgs = [(ch.topic, sc.name, m) for sc, ch, _, m in reader.iter_decoded_messages()]
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == len(msgs)
    return meta, msgs


def test_a_shard_decodes_with_the_official_reader(run_dir: Path) -> None:
    shards = sorted((run_dir / "shards" / "mug").glob("*.mcap"))
    assert shards, "no shards written"
    meta, msgs = read_all(shards[0])
    assert meta["tgrasp"]["object"] == "mug"
    assert "[physics]" in meta["tgrasp"]["config"]
    topics = {t for t, _, _ in msgs}
    assert {"/grasp", "/progress"} <= topics
    schemas = {t: s for t, s, _ in msgs}
    assert schemas["/grasp"] == "tgrasp.v1.Grasp"
    assert schemas["/progress"] == "tgrasp.v1.Progress"


def test_every_field_of_both_record_kinds(run_dir: Path) -> None:
    meta, msgs = read_all(run_dir / "merged" / "mug.mcap")
    labels = json.loads(meta["tgrasp"]["tasks"])
    grasps = [m for t, _, m in msgs if t == "/grasp"]
    uses = [m for t, _, m in msgs if t == "/use"]
    assert grasps and uses, "the mug gives viable grasps with use records"
    by_index = {}
    for g in grasps:
        for f in GRASP_FIELDS:
            assert hasattr(g, f), f
        assert g.object == "mug"
        assert len(g.x) == 6 and all(0.0 <= v <= 1.0 for v in g.x)
        q = (g.pregrasp.qw, g.pregrasp.qx, g.pregrasp.qy, g.pregrasp.qz)
        assert abs(sum(v * v for v in q) - 1.0) < 1e-9
        assert g.status in (1, 2, 3, 4)
        assert len(g.dofs) == 4
        for c in g.contacts:
            assert len(c.point) == 3 and len(c.normal) == 3
            assert abs(math.sqrt(sum(v * v for v in c.normal)) - 1.0) < 1e-5
            assert c.mu == pytest.approx(1.0)
        assert g.torque_normaliser_m > 0.0
        assert g.force_closure == (g.epsilon > 0.0)
        if g.force_closure:
            assert len(g.e_h) == 6 and len(g.e_h_status) == 6
        assert g.viable == (g.epsilon > 0.15 and len(g.e_h) == 6 and sum(g.e_h) < 250.0)
        assert g.inertia_kg_m2 > 0.0
        by_index[g.sample_index] = g
    indices = [g.sample_index for g in grasps]
    assert indices == sorted(indices), "merged file is in sample order"
    for u in uses:
        for f in USE_FIELDS:
            assert hasattr(u, f), f
        assert by_index[u.sample_index].viable, "use records only for viable grasps"
        assert len(u.point) == 3 and len(u.normal) == 3
        assert abs(math.sqrt(sum(v * v for v in u.normal)) - 1.0) < 1e-5
        assert u.e_i >= 0.0 and u.u_tau >= 0.0
        assert 0.0 <= u.delta <= 1.0 + 1e-6
        assert len(u.scores) == len(labels)
        pick = u.scores[labels.index("pick/default")]
        assert pick == pytest.approx(-sum(by_index[u.sample_index].e_h), rel=1e-6)

"""NEEM exports (Turtle, JSON-LD, RDF/XML, PROV-JSON, KnowRob) and the KnowRob round trip."""

from __future__ import annotations

import io
import json
import math
import subprocess
import tarfile
import time
from collections.abc import Callable, Iterator
from datetime import datetime
from decimal import Decimal
from pathlib import Path

import bson
import neem_data
import pytest
import rdflib
from prov.model import ProvDocument
from rdflib import Graph, Literal, Namespace, URIRef
from rdflib.compare import isomorphic
from rdflib.namespace import RDF, XSD
from server import TRACEKB, Server

from tracekb.client import KBClient, KBError
from tracekb.client.values import TRACEBOT
from tracekb.kb import KnowledgeBase
from tracekb.kb.neem import exports
from tracekb.kb.neem.exports import FORMATS, audit_bundle_from_file
from tracekb.kb.trail import audit

ADMIN = "exports-admin-secret"
TB = Namespace(TRACEBOT)
DUL = Namespace("http://www.ontologydesignpatterns.org/ont/dul/DUL.owl#")
SOMA = Namespace("http://www.ease-crc.org/ont/SOMA.owl#")


@pytest.fixture(scope="module")
def source(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Server, neem_data.Recorded, dict[str, bytes]]]:
    root = tmp_path_factory.mktemp("exports")
    srv = Server("--data", str(root / "data"), admin=ADMIN).start()
    try:
        recorded = neem_data.record(srv.url, ADMIN, root / "outbox.sqlite")
        with KBClient(srv.url, ADMIN) as kb:
            files = {fmt: kb.export(recorded.id, fmt) for fmt in FORMATS}
        yield srv, recorded, files
    finally:
        srv.stop()


@pytest.fixture(scope="module")
def target(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    srv = Server("--data", str(tmp_path_factory.mktemp("import") / "data"), admin=ADMIN).start()
    try:
        yield srv
    finally:
        srv.stop()


@pytest.mark.filterwarnings("ignore:ConjunctiveGraph is deprecated:DeprecationWarning")  # inside rdflib's JSON-LD parser
def test_the_rdf_formats_parse_and_hold_the_same_graph(source) -> None:
    _, rec, files = source
    graphs = {}
    for fmt, parser in (("turtle", "turtle"), ("owl", "xml"), ("jsonld", "json-ld")):
        graphs[fmt] = Graph().parse(data=files[fmt], format=parser)
    assert isomorphic(graphs["turtle"], graphs["owl"]) and isomorphic(graphs["turtle"], graphs["jsonld"])
    g = graphs["turtle"]
    episode, grasp, seal = URIRef(rec.episode), URIRef(rec.grasp), URIRef(rec.seal)
    assert (episode, RDF.type, SOMA.Episode) in g
    assert (episode, DUL.hasConstituent, grasp) in g and (grasp, DUL.hasConstituent, URIRef(rec.grasped)) in g
    assert (URIRef(rec.pour), SOMA.hasExecutionState, SOMA.ExecutionState_Failed) in g
    assert (seal, TB.hasVerificationResult, Literal(False)) in g
    assert (seal, TB.hasEvidence, Literal(neem_data.IMAGE.reference)) in g
    assert (grasp, DUL.hasParticipant, TB.canister_1) in g and (TB.canister_1, DUL.hasRole, TB.canister_role_7) in g
    interval = g.value(grasp, DUL.hasTimeInterval)
    assert g.value(interval, SOMA.hasIntervalBegin).toPython() < g.value(interval, SOMA.hasIntervalEnd).toPython()


def test_interval_times_are_utc_date_times_with_the_exact_value_in_our_namespace(source, monkeypatch) -> None:
    srv, rec, files = source
    monkeypatch.setattr(rdflib, "NORMALIZE_LITERALS", False)  # the lexical forms as written, not to the µs
    with KBClient(srv.url, ADMIN) as kb:
        grasp_node = kb.neem(rec.id)["children"][0]
    for fmt, parser in (("turtle", "turtle"), ("owl", "xml"), ("jsonld", "json-ld")):
        g = Graph().parse(data=files[fmt], format=parser)
        interval = g.value(URIRef(rec.grasp), DUL.hasTimeInterval)
        assert str(interval).startswith(TRACEBOT + "TimeInterval_"), fmt  # not minted in DUL's namespace
        for prop, seconds in ((SOMA.hasIntervalBegin, grasp_node["begin"]), (SOMA.hasIntervalEnd, grasp_node["end"])):
            value = g.value(interval, prop)
            assert value.datatype == XSD.dateTime and str(value).endswith("Z"), (fmt, value)
            whole, _, fraction = str(value)[:-1].partition(".")
            exact = Decimal(int(datetime.fromisoformat(whole + "+00:00").timestamp())) + Decimal("0." + (fraction or "0"))
            assert float(exact) == seconds, (fmt, value, seconds)


def test_prov_json_has_activities_agents_qualified_usage_and_derived_results(source) -> None:
    _, rec, files = source
    doc = ProvDocument.deserialize(content=files["prov-json"].decode(), format="json")
    raw = json.loads(files["prov-json"])
    activities = {k for k in raw["activity"]}
    for iri in (rec.episode, rec.grasp, rec.pour, rec.grasped, rec.seal):
        assert "tracebot:" + iri.rsplit("#", 1)[1] in activities
    (agent,) = raw["agent"].values()
    assert agent["prov:type"]["$"] == "prov:SoftwareAgent" and agent["prov:label"] == "admin (TRACEKB_ADMIN_TOKEN)"
    assert len(raw["wasAssociatedWith"]) == 5
    roles = {u["prov:role"]["$"] for u in raw["used"].values() if u["prov:entity"] == "tracebot:canister_1"}
    assert roles == {"tracebot:canister_role_7", "tracebot:participant"}
    seal_result = "tracebot:" + rec.seal.rsplit("#", 1)[1] + "_result"
    assert raw["entity"][seal_result]["prov:value"] is False
    derived = {(d["prov:generatedEntity"], d["prov:usedEntity"]) for d in raw["wasDerivedFrom"].values()}
    assert (seal_result, "sha256:" + neem_data.IMAGE.sha256) in derived
    assert len(doc.get_records()) > 20


def test_the_knowrob_export_is_a_mongodump_directory_of_knowrob_triples(source) -> None:
    _, rec, files = source
    with tarfile.open(fileobj=io.BytesIO(files["knowrob"])) as tar:
        names = set(tar.getnames())
        assert names == {f"{rec.id}/{n}" for n in ("triples.bson", "triples.metadata.json", "neem.json", "audit.json")}
        docs = bson.decode_all(tar.extractfile(f"{rec.id}/triples.bson").read())
        meta = json.loads(tar.extractfile(f"{rec.id}/neem.json").read())
    assert meta["iri"] == rec.episode and meta["name"] == "sterility-test-7" and meta["facts"] == len(docs)
    for doc in docs:
        assert {"s", "p", "o", "p*", "o*", "graph", "scope"} <= doc.keys()
        assert doc["p"] in doc["p*"] and doc["o"] in doc["o*"]
    types = [d for d in docs if d["s"] == rec.grasp and d["p"] == str(RDF.type)]
    assert str(DUL.Event) in types[0]["o*"]  # o*: the super-classes, as KnowRob stores them
    verdict = next(d for d in docs if d["s"] == rec.seal and d["p"] == str(TB.hasVerificationResult))
    assert verdict["o"] is False and "datatype" not in verdict
    label = next(d for d in docs if d["s"] == rec.episode and d["p"] == "http://www.w3.org/2000/01/rdf-schema#label")
    assert label["datatype"].endswith("#string")
    assert label["scope"]["time"] == {"since": 0.0, "until": math.inf}


def verify(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(TRACEKB), "verify", *map(str, args)], capture_output=True, text=True, timeout=60)


def data_of(srv: Server) -> Path:
    return Path(srv.args[srv.args.index("--data") + 1])


def test_every_export_verifies_against_a_trusted_key_and_only_as_consistent_without(source, tmp_path: Path) -> None:
    srv, rec, files = source
    data = data_of(srv)
    for fmt, content in files.items():
        path = tmp_path / f"neem.{FORMATS[fmt][1]}"
        path.write_bytes(content)
        bundle = audit_bundle_from_file(path)
        assert audit.verify_bundle(bundle) == [] and bundle["export"]["format"] == fmt, fmt
        named = [json.loads(e["entry"]) for e in bundle["entries"]]
        assert any(rec.episode in e["query"] for e in named), fmt
        for trusted in (["--data", data], ["--key", data / "audit.pub"]):
            done = verify("--export", path, *trusted)
            assert done.returncode == 0 and done.stdout.startswith("ok: "), (fmt, done.stderr)
            assert f"the {fmt} content" in done.stdout and done.stdout.count("\n") == 1
        alone = verify("--export", path)  # nothing vouches for the key the export carries
        assert alone.returncode == 3, (fmt, alone.stdout, alone.stderr)
        assert alone.stdout.startswith("internally consistent only, not verified") and "ok" not in alone.stdout
    # one changed byte in a carried entry makes the proof fail
    bundle = json.loads(files["jsonld"])
    entry = bundle["audit"]["entries"][0]
    entry["entry"] = entry["entry"].replace('"op":"', '"op":"x', 1)
    (tmp_path / "tampered.jsonld").write_text(json.dumps(bundle))
    done = verify("--export", tmp_path / "tampered.jsonld")
    assert done.returncode == 1 and "inclusion proof" in done.stderr


def _retar(content: bytes, change: dict[str, Callable[[bytes], bytes]]) -> bytes:
    """The tar with the members whose base name is in `change` rewritten."""
    out = io.BytesIO()
    with tarfile.open(fileobj=io.BytesIO(content)) as src, tarfile.open(fileobj=out, mode="w") as dst:
        for member in src.getmembers():
            data = src.extractfile(member).read()
            data = change.get(Path(member.name).name, lambda d: d)(data)
            member.size = len(data)
            dst.addfile(member, io.BytesIO(data))
    return out.getvalue()


def _forged_verdicts(files: dict[str, bytes], rec: neem_data.Recorded) -> dict[str, bytes]:
    """Each export with the failed seal check's verdict turned into a pass, the bundle left alone."""
    seal = rec.seal.rsplit("#", 1)[1]
    ttl = files["turtle"].decode()
    at = ttl.index(f"tracebot:{seal}\n")
    forged = {"turtle": (ttl[:at] + ttl[at:].replace("tracebot:hasVerificationResult false",
                                                      "tracebot:hasVerificationResult true", 1)).encode()}
    owl = files["owl"].decode()
    at = owl.index(f'rdf:about="{rec.seal}"')
    forged["owl"] = (owl[:at] + owl[at:].replace('#boolean">false<', '#boolean">true<', 1)).encode()
    doc = json.loads(files["jsonld"])
    node = next(n for n in doc["@graph"] if n["@id"] == f"tracebot:{seal}")
    node["tracebot:hasVerificationResult"] = [True]
    forged["jsonld"] = json.dumps(doc, indent=1).encode()
    doc = json.loads(files["prov-json"])
    doc["entity"][f"tracebot:{seal}_result"]["prov:value"] = True
    forged["prov-json"] = json.dumps(doc).encode()

    def flip(triples: bytes) -> bytes:
        docs = bson.decode_all(triples)
        for d in docs:
            if d["s"] == rec.seal and d["p"] == str(TB.hasVerificationResult):
                d["o"] = True
        return b"".join(bson.encode(d) for d in docs)

    forged["knowrob"] = _retar(files["knowrob"], {"triples.bson": flip})
    return forged


def test_a_changed_fact_or_a_renamed_episode_fails_verification_in_every_format(source, tmp_path: Path) -> None:
    srv, rec, files = source
    data = data_of(srv)
    renamed = {fmt: content.replace(rec.id.encode(), b"Episode_renamed") for fmt, content in files.items()
               if fmt in ("turtle", "owl")}  # there the bundle is base64, untouched by the rename
    for name, forgeries in (("verdict", _forged_verdicts(files, rec)), ("rename", renamed)):
        for fmt, content in forgeries.items():
            assert content != files[fmt], (name, fmt)
            path = tmp_path / f"{name}.{FORMATS[fmt][1]}"
            path.write_bytes(content)
            assert audit.verify_bundle(audit_bundle_from_file(path)) == []  # the proofs alone still hold
            for trusted in ([], ["--data", data]):
                done = verify("--export", path, *trusted)
                assert done.returncode == 1 and done.stdout == "", (name, fmt, trusted, done.stdout)
                assert "content was changed" in done.stderr and done.stderr.count("\n") == 1, done.stderr
    # the JSON formats are compared in canonical form: re-indenting changes no fact
    path = tmp_path / "reindented.jsonld"
    path.write_text(json.dumps(json.loads(files["jsonld"]), indent=2))
    assert verify("--export", path, "--data", data).returncode == 0


def test_an_export_signed_by_another_store_fails_against_the_trusted_key(source, tmp_path: Path) -> None:
    srv, rec, files = source
    target = Server("--data", str(tmp_path / "other"), admin=ADMIN).start()
    try:
        with KBClient(target.url, ADMIN) as other:
            other.import_neem(files["knowrob"])
            copy = other.export(rec.id, "turtle")  # the same facts, proven and signed by the other store
    finally:
        target.stop()
    path = tmp_path / "copy.ttl"
    path.write_bytes(copy)
    assert verify("--export", path).returncode == 3
    for trusted in (["--data", data_of(srv)], ["--key", data_of(srv) / "audit.pub"]):
        done = verify("--export", path, *trusted)
        assert done.returncode == 1 and "another key" in done.stderr and done.stderr.count("\n") == 1, done.stderr
    done = verify("--data", data_of(target), "--key", data_of(srv) / "audit.pub")
    assert done.returncode == 1 and "another key" in done.stderr


def test_round_trip_through_knowrob_gives_the_same_answers(source, target) -> None:
    srv, rec, files = source
    with KBClient(target.url, ADMIN) as b, KBClient(srv.url, ADMIN) as a:
        assert b.ask(f"is_episode('{rec.episode}')").truth == "unknown"
        imported = b.import_neem(files["knowrob"])
        assert imported["id"] == rec.id and imported["audit"]["verified"] is True
        for query, count in neem_data.queries(rec.episode).items():
            there, here = a.ask(query), b.ask(query)
            assert here.truth == there.truth == "true" and len(here.solutions) == count, query
            assert sorted(map(repr, here.solutions)) == sorted(map(repr, there.solutions)), query
        assert b.neem(rec.id) == a.neem(rec.id)
        assert [n for n in b.neems() if n["id"] == rec.id] == [n for n in a.neems() if n["id"] == rec.id]


def test_an_export_from_a_fork_of_the_store_fails_against_the_original(source, tmp_path: Path) -> None:
    srv, rec, _ = source
    data, fork = data_of(srv), tmp_path / "fork"
    assert subprocess.run([str(TRACEKB), "backup", str(fork), "--data", str(data)], capture_output=True).returncode == 0
    with KnowledgeBase(data_dir=fork) as kb:  # the same key, a journal of its own from here on
        kb.tell("triple(tracebot:fork_marker, rdfs:label, \"only in the fork\")")
        copy = exports.export(kb, rec.id, "turtle").content
    with KBClient(srv.url, ADMIN) as kb:
        kb.tell("triple(tracebot:fork_marker, rdfs:label, \"only in the original\")")
    path = tmp_path / "fork.ttl"
    path.write_bytes(copy)
    assert verify("--export", path, "--key", data / "audit.pub").returncode == 0  # the key alone cannot tell
    done = verify("--export", path, "--data", data)
    assert done.returncode == 1 and "fork.ttl.checkpoint" in done.stderr and done.stderr.count("\n") == 1, done.stderr


def test_an_import_with_changed_facts_is_refused_and_tells_nothing(source, target) -> None:
    _, rec, files = source
    forged = _forged_verdicts(files, rec)["knowrob"]
    with KBClient(target.url, ADMIN) as b:
        before = b.ask("triple(S, P, O)", limit=100_000).solutions
        with pytest.raises(KBError) as refused:
            b.import_neem(forged)
        assert refused.value.status == 400 and refused.value.type == "integrity_error"
        assert "content was changed" in str(refused.value)
        assert b.ask("triple(S, P, O)", limit=100_000).solutions == before


def test_an_import_with_a_tampered_bundle_is_refused_and_tells_nothing(source, target) -> None:
    _, rec, files = source
    out = io.BytesIO()
    with tarfile.open(fileobj=io.BytesIO(files["knowrob"])) as src, tarfile.open(fileobj=out, mode="w") as dst:
        for member in src.getmembers():
            data = src.extractfile(member).read()
            if member.name.endswith("audit.json"):
                bundle = json.loads(data)
                bundle["entries"][0]["entry"] = bundle["entries"][0]["entry"].replace('"actor":"', '"actor":"X', 1)
                data = json.dumps(bundle).encode()
            if member.name.endswith("neem.json"):
                data = data.replace(rec.id.encode(), b"Episode_forged")
            member.size = len(data)
            dst.addfile(member, io.BytesIO(data))
    with KBClient(target.url, ADMIN) as b:
        before = b.ask("triple(S, P, O)", limit=100_000).solutions
        with pytest.raises(KBError) as refused:
            b.import_neem(out.getvalue())
        assert refused.value.status == 400 and refused.value.type == "integrity_error"
        assert b.ask("triple(S, P, O)", limit=100_000).solutions == before


def test_exports_as_of_a_past_time_hold_what_was_known_then(source) -> None:
    srv, rec, _ = source
    comment = URIRef("http://www.w3.org/2000/01/rdf-schema#comment")
    with KBClient(srv.url, ADMIN) as kb:
        before = time.time()
        time.sleep(0.01)
        kb.tell(f"triple('{rec.seal}', rdfs:comment, \"reviewed again later\")")
        then = Graph().parse(data=kb.export(rec.id, "turtle", as_of=before), format="turtle")
        now = Graph().parse(data=kb.export(rec.id, "turtle"), format="turtle")
    assert (URIRef(rec.seal), comment, Literal("reviewed again later")) in now
    assert (URIRef(rec.seal), comment, None) not in then
    assert len(now) == len(then) + 1


def test_objects_named_true_false_or_null_are_exported_as_the_resources_asks_give(tmp_path: Path) -> None:
    # The bridge gives the atoms true, false and null as JSON constants; an export named them
    # through an IRI table and failed on a bool.  Asks give them as resources, as for `fred`.
    kb = KnowledgeBase(tmp_path / "kb")
    try:
        told = kb.tell("new_iri(E), is_episode(E), triple(E, 'http://example.org/flag', true), "
                       "triple(E, 'http://example.org/off', false), triple(E, 'http://example.org/who', fred), "
                       "triple(E, 'http://example.org/none', null)")
        iri = told["bindings"]["E"]["@id"]
        asked = kb.ask(f"triple('{iri}', 'http://example.org/flag', X)")
        assert asked["solutions"] == [{"X": {"@id": "true"}}]
        graph = Graph().parse(data=exports.export(kb, iri.rsplit("#", 1)[1], "turtle").content, format="turtle")
        ex = Namespace("http://example.org/")
        for p, name in (("flag", "true"), ("off", "false"), ("who", "fred"), ("none", "null")):
            [value] = graph.objects(URIRef(iri), ex[p])
            assert isinstance(value, URIRef) and str(value).endswith(name), (p, value)
        for format in FORMATS:
            assert exports.export(kb, iri.rsplit("#", 1)[1], format).content
    finally:
        kb.close()

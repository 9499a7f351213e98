"""OWL/XML (`.owx`) files: converted to the RDF graph the W3C mapping gives, then loaded
and reasoned over like any ontology (tracekb.kb.owl.owl_xml)."""

from __future__ import annotations

from pathlib import Path

import pytest
import rdflib
from rdflib.compare import graph_diff, isomorphic, to_isomorphic

from tracekb.kb import KnowledgeBase
from tracekb.kb.errors import QueryError
from tracekb.kb.owl.owl_xml import is_owl_xml, parse

BOOL = 'datatypeIRI="http://www.w3.org/2001/XMLSchema#boolean"'
OWX = f"""<?xml version="1.0"?>
<Ontology xmlns="http://www.w3.org/2002/07/owl#"
     xml:base="http://example.org/grasp"
     xmlns:xml="http://www.w3.org/XML/1998/namespace"
     ontologyIRI="http://example.org/grasp">
    <Prefix name="" IRI="http://example.org/grasp#"/>
    <Prefix name="owl" IRI="http://www.w3.org/2002/07/owl#"/>
    <Prefix name="xsd" IRI="http://www.w3.org/2001/XMLSchema#"/>
    <Prefix name="rdfs" IRI="http://www.w3.org/2000/01/rdf-schema#"/>
    <Import>http://example.org/elsewhere.owl</Import>
    <Annotation>
        <AnnotationProperty abbreviatedIRI="rdfs:comment"/>
        <Literal>A grasp example in OWL/XML</Literal>
    </Annotation>
    <Declaration><Class IRI="#Canister"/></Declaration>
    <Declaration><Class abbreviatedIRI=":Object"/></Declaration>
    <Declaration><Class IRI="#GraspableObject"/></Declaration>
    <Declaration><Class IRI="#Grab"/></Declaration>
    <Declaration><Class IRI="#Tray"/></Declaration>
    <Declaration><ObjectProperty IRI="#has_parameter"/></Declaration>
    <Declaration><ObjectProperty IRI="#parameter_of"/></Declaration>
    <Declaration><DataProperty IRI="#is_graspable"/></Declaration>
    <Declaration><DataProperty IRI="#is_feasible"/></Declaration>
    <Declaration><DataProperty IRI="#hasWeight"/></Declaration>
    <Declaration><NamedIndividual IRI="#canister_1"/></Declaration>
    <SubClassOf>
        <Annotation>
            <AnnotationProperty abbreviatedIRI="rdfs:comment"/>
            <Literal>axiom annotations are dropped</Literal>
        </Annotation>
        <Class IRI="#Canister"/>
        <Class IRI="#Object"/>
    </SubClassOf>
    <EquivalentClasses>
        <Class IRI="#GraspableObject"/>
        <ObjectIntersectionOf>
            <Class IRI="#Object"/>
            <DataHasValue>
                <DataProperty IRI="#is_graspable"/>
                <Literal {BOOL}>true</Literal>
            </DataHasValue>
        </ObjectIntersectionOf>
    </EquivalentClasses>
    <SubClassOf>
        <Class IRI="#Grab"/>
        <ObjectExactCardinality cardinality="1">
            <ObjectProperty IRI="#has_parameter"/>
            <Class IRI="#Object"/>
        </ObjectExactCardinality>
    </SubClassOf>
    <SubClassOf>
        <Class IRI="#Tray"/>
        <ObjectComplementOf><ObjectSomeValuesFrom>
            <ObjectInverseOf><ObjectProperty IRI="#has_parameter"/></ObjectInverseOf>
            <Class IRI="#Grab"/>
        </ObjectSomeValuesFrom></ObjectComplementOf>
    </SubClassOf>
    <DisjointClasses>
        <Class IRI="#Canister"/>
        <Class IRI="#Tray"/>
        <Class IRI="#Grab"/>
    </DisjointClasses>
    <InverseObjectProperties>
        <ObjectProperty IRI="#has_parameter"/>
        <ObjectProperty IRI="#parameter_of"/>
    </InverseObjectProperties>
    <FunctionalDataProperty><DataProperty IRI="#is_graspable"/></FunctionalDataProperty>
    <DataPropertyRange>
        <DataProperty IRI="#is_graspable"/>
        <Datatype abbreviatedIRI="xsd:boolean"/>
    </DataPropertyRange>
    <ClassAssertion><Class IRI="#Canister"/><NamedIndividual IRI="#canister_1"/></ClassAssertion>
    <DataPropertyAssertion>
        <DataProperty IRI="#is_graspable"/>
        <NamedIndividual IRI="#canister_1"/>
        <Literal {BOOL}>true</Literal>
    </DataPropertyAssertion>
    <ObjectPropertyAssertion>
        <ObjectProperty IRI="#parameter_of"/>
        <NamedIndividual IRI="#canister_1"/>
        <NamedIndividual IRI="#grab_1"/>
    </ObjectPropertyAssertion>
    <ClassAssertion><Class IRI="#Grab"/><NamedIndividual IRI="#grab_1"/></ClassAssertion>
    <AnnotationAssertion>
        <AnnotationProperty abbreviatedIRI="rdfs:label"/>
        <IRI>#Canister</IRI>
        <Literal xml:lang="en">canister</Literal>
    </AnnotationAssertion>
    <DLSafeRule>
        <Annotation>
            <AnnotationProperty abbreviatedIRI="rdfs:label"/>
            <Literal>Precondition:Grab</Literal>
        </Annotation>
        <Body>
            <ClassAtom><Class IRI="#Grab"/><Variable IRI="urn:swrl:var#a"/></ClassAtom>
            <ObjectPropertyAtom>
                <ObjectProperty IRI="#has_parameter"/>
                <Variable IRI="urn:swrl:var#a"/>
                <Variable IRI="urn:swrl:var#x"/>
            </ObjectPropertyAtom>
            <ClassAtom><Class IRI="#GraspableObject"/><Variable IRI="urn:swrl:var#x"/></ClassAtom>
        </Body>
        <Head>
            <DataPropertyAtom>
                <DataProperty IRI="#is_feasible"/>
                <Variable IRI="urn:swrl:var#a"/>
                <Literal {BOOL}>true</Literal>
            </DataPropertyAtom>
        </Head>
    </DLSafeRule>
    <DLSafeRule>
        <Annotation>
            <AnnotationProperty abbreviatedIRI="rdfs:label"/>
            <Literal>Heavy</Literal>
        </Annotation>
        <Body>
            <ClassAtom><Class IRI="#Canister"/><Variable IRI="urn:swrl:var#c"/></ClassAtom>
            <DataPropertyAtom>
                <DataProperty IRI="#hasWeight"/>
                <Variable IRI="urn:swrl:var#c"/>
                <Variable IRI="urn:swrl:var#w"/>
            </DataPropertyAtom>
            <BuiltInAtom IRI="http://www.w3.org/2003/11/swrlb#greaterThan">
                <Variable IRI="urn:swrl:var#w"/>
                <Literal datatypeIRI="http://www.w3.org/2001/XMLSchema#decimal">0.5</Literal>
            </BuiltInAtom>
        </Body>
        <Head>
            <ClassAtom><Class IRI="#Heavy"/><Variable IRI="urn:swrl:var#c"/></ClassAtom>
        </Head>
    </DLSafeRule>
    <SubClassOf><Class IRI="#Tray"/><FancyNewClassExpression/></SubClassOf>
    <FutureAxiom><Class IRI="#Tray"/></FutureAxiom>
</Ontology>
"""

# What the W3C OWL 2 mapping to RDF graphs gives for the same axioms (SWRL as Protégé writes it).
TURTLE = """@prefix : <http://example.org/grasp#> .
@prefix owl: <http://www.w3.org/2002/07/owl#> .
@prefix rdf: <http://www.w3.org/1999/02/22-rdf-syntax-ns#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
@prefix xsd: <http://www.w3.org/2001/XMLSchema#> .
@prefix swrl: <http://www.w3.org/2003/11/swrl#> .
@prefix swrlb: <http://www.w3.org/2003/11/swrlb#> .
<http://example.org/grasp> a owl:Ontology ; owl:imports <http://example.org/elsewhere.owl> ;
    rdfs:comment "A grasp example in OWL/XML" .
:Canister a owl:Class ; rdfs:subClassOf :Object ; rdfs:label "canister"@en .
:Object a owl:Class .
:GraspableObject a owl:Class ; owl:equivalentClass [ a owl:Class ; owl:intersectionOf ( :Object
    [ a owl:Restriction ; owl:onProperty :is_graspable ; owl:hasValue true ] ) ] .
:Grab a owl:Class ; rdfs:subClassOf [ a owl:Restriction ; owl:onProperty :has_parameter ;
    owl:qualifiedCardinality "1"^^xsd:nonNegativeInteger ; owl:onClass :Object ] .
:Tray a owl:Class ; rdfs:subClassOf [ a owl:Class ; owl:complementOf [ a owl:Restriction ;
    owl:onProperty [ owl:inverseOf :has_parameter ] ; owl:someValuesFrom :Grab ] ] .
[ a owl:AllDisjointClasses ; owl:members ( :Canister :Tray :Grab ) ] .
:has_parameter a owl:ObjectProperty ; owl:inverseOf :parameter_of .
:parameter_of a owl:ObjectProperty .
:is_graspable a owl:DatatypeProperty, owl:FunctionalProperty ; rdfs:range xsd:boolean .
:is_feasible a owl:DatatypeProperty .
:hasWeight a owl:DatatypeProperty .
:canister_1 a owl:NamedIndividual, :Canister ; :is_graspable true ; :parameter_of :grab_1 .
:grab_1 a :Grab .
<urn:swrl:var#a> a swrl:Variable . <urn:swrl:var#x> a swrl:Variable .
<urn:swrl:var#c> a swrl:Variable . <urn:swrl:var#w> a swrl:Variable .
[ a swrl:Imp ; rdfs:label "Precondition:Grab" ;
  swrl:body ( [ a swrl:ClassAtom ; swrl:classPredicate :Grab ; swrl:argument1 <urn:swrl:var#a> ]
              [ a swrl:IndividualPropertyAtom ; swrl:propertyPredicate :has_parameter ;
                swrl:argument1 <urn:swrl:var#a> ; swrl:argument2 <urn:swrl:var#x> ]
              [ a swrl:ClassAtom ; swrl:classPredicate :GraspableObject ; swrl:argument1 <urn:swrl:var#x> ] ) ;
  swrl:head ( [ a swrl:DatavaluedPropertyAtom ; swrl:propertyPredicate :is_feasible ;
                swrl:argument1 <urn:swrl:var#a> ; swrl:argument2 true ] ) ] .
[ a swrl:Imp ; rdfs:label "Heavy" ;
  swrl:body ( [ a swrl:ClassAtom ; swrl:classPredicate :Canister ; swrl:argument1 <urn:swrl:var#c> ]
              [ a swrl:DatavaluedPropertyAtom ; swrl:propertyPredicate :hasWeight ;
                swrl:argument1 <urn:swrl:var#c> ; swrl:argument2 <urn:swrl:var#w> ]
              [ a swrl:BuiltinAtom ; swrl:builtin swrlb:greaterThan ;
                swrl:arguments ( <urn:swrl:var#w> 0.5 ) ] ) ;
  swrl:head ( [ a swrl:ClassAtom ; swrl:classPredicate :Heavy ; swrl:argument1 <urn:swrl:var#c> ] ) ] .
"""
EX = "http://example.org/grasp#"


def test_owl_xml_maps_to_the_w3c_rdf_graph() -> None:
    graph, warnings = parse(OWX.encode(), "grasp.owx")
    expected = rdflib.Graph().parse(data=TURTLE, format="turtle")
    if not isomorphic(graph, expected):
        _, only_here, only_expected = graph_diff(to_isomorphic(graph), to_isomorphic(expected))
        pytest.fail(f"only converted: {sorted(only_here)}\nonly expected: {sorted(only_expected)}")
    assert warnings == ["OWL/XML FancyNewClassExpression is not supported: 1 axiom(s) left out",
                        "OWL/XML FutureAxiom is not supported: 1 axiom(s) left out"]


def test_an_owx_file_loads_and_its_rules_and_definitions_reason(tmp_path: Path) -> None:
    file = tmp_path / "grasp.owx"
    file.write_text(OWX)
    with KnowledgeBase() as kb:
        loaded = kb.load_ontology(file)
        assert any("FutureAxiom" in w for w in loaded["warnings"])
        assert any("elsewhere.owl" in w and "not loaded" in w for w in loaded["warnings"])
        assert kb.ask("swrl_rule(L, _, _)")["solutions"] == [{"L": "Precondition:Grab"}, {"L": "Heavy"}]
        # grab_1 has the canister as parameter only through the inverse; the canister is
        # graspable by the equivalent-class definition.
        reply = kb.ask(f"holds('{EX}grab_1', '{EX}is_feasible', true)", explain=True)
        assert reply["truth"] == "true", reply
        assert {"rule": "Precondition:Grab"} in reply["explanation"]["because"]
        assert kb.ask(f"has_type('{EX}canister_1', '{EX}Tray')")["truth"] == "false"   # DisjointClasses
        kb.tell(f"triple('{EX}canister_1', '{EX}hasWeight', 0.7)")
        assert kb.ask(f"has_type('{EX}canister_1', '{EX}Heavy')")["truth"] == "true"


def test_owl_xml_is_recognised_by_content_too(tmp_path: Path) -> None:
    assert is_owl_xml(OWX.encode())
    assert not is_owl_xml(b'<rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#"/>')
    file = tmp_path / "grasp.owl"                     # OWL/XML saved as .owl
    file.write_text(OWX)
    with KnowledgeBase() as kb:
        kb.load_ontology(file)
        assert kb.ask(f"has_type('{EX}grab_1', '{EX}Grab')")["truth"] == "true"


def test_broken_owl_xml_is_one_clear_error(tmp_path: Path) -> None:
    file = tmp_path / "broken.owx"
    file.write_text(OWX[:-40])
    with KnowledgeBase() as kb:
        with pytest.raises(QueryError) as error:
            kb.load_ontology(file)
        assert error.value.type == "syntax_error"
        assert error.value.message.startswith("broken.owx: not well-formed XML")
        assert kb.statistics()["current_facts"] == 0
    undeclared = OWX.replace('<Class abbreviatedIRI=":Object"/>', '<Class abbreviatedIRI="nope:Object"/>')
    with pytest.raises(QueryError) as error:
        parse(undeclared.encode(), "x.owx")
    assert error.value.type == "existence_error" and "nope" in error.value.message

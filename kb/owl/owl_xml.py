"""OWL/XML files (`.owx`) to an RDF graph, with the standard library's XML parser.

rdflib does not read the OWL 2 XML serialization.  This module maps its
elements onto RDF triples as the W3C "OWL 2 Web Ontology Language: Mapping to
RDF Graphs" does, for the constructs ontologies and Protégé actually write:
declarations, class and property axioms, class expressions, data ranges,
assertions, annotations and SWRL rules (`DLSafeRule`, written out as
`swrl:Imp` resources, so `tracekb.kb.owl.swrl` reads them like rules in RDF/XML).  An
element it does not know is reported, once per element name, and left out:
the rest of the file still loads.  Axiom annotations are dropped (their RDF
form is a reification nobody queries), except the labels of rules.
"""

from __future__ import annotations

import io
import xml.etree.ElementTree as ElementTree
from collections.abc import Callable, Iterable
from urllib.parse import urljoin

from rdflib import OWL, RDF, RDFS, XSD, BNode, Graph, Literal, URIRef
from rdflib.term import Node

from tracekb.kb.errors import QueryError

from .swrl import SWRL

NS = "{http://www.w3.org/2002/07/owl#}"
XML_NS = "{http://www.w3.org/XML/1998/namespace}"
ONTOLOGY = NS + "Ontology"
# Prefixes an OWL/XML file may use without declaring them.
STANDARD_PREFIXES = {
    "rdf": str(RDF), "rdfs": str(RDFS), "xsd": str(XSD), "owl": str(OWL),
    "xml": "http://www.w3.org/XML/1998/namespace",
}


def is_owl_xml(data: bytes) -> bool:
    """Whether data is an OWL/XML document (its root is owl:Ontology); reads only up to
    the root element."""
    try:
        for _, element in ElementTree.iterparse(io.BytesIO(data), events=("start",)):
            return element.tag == ONTOLOGY
    except ElementTree.ParseError:
        return False
    return False


def parse(data: bytes, name: str) -> tuple[Graph, list[str]]:
    """The RDF graph of an OWL/XML document, and a warning per unsupported element name."""
    try:
        root = ElementTree.fromstring(data)
    except ElementTree.ParseError as exc:
        raise QueryError("syntax_error", f"{name}: not well-formed XML: {exc}") from None
    if root.tag != ONTOLOGY:
        raise QueryError("syntax_error", f"{name}: not OWL/XML (root element {root.tag})")
    converter = _Converter(root)
    converter.ontology(root)
    warnings = [f"OWL/XML {construct} is not supported: {count} axiom(s) left out"
                for construct, count in sorted(converter.unsupported.items())]
    return converter.graph, warnings


def _local(tag: str) -> str:
    return tag[len(NS):] if tag.startswith(NS) else tag


class _Unsupported(Exception):
    """An element this converter does not map; its axiom is left out."""


class _Converter:
    def __init__(self, root: ElementTree.Element) -> None:
        self.graph = Graph()
        self.base = root.get(XML_NS + "base") or root.get("ontologyIRI") or ""
        self.prefixes = dict(STANDARD_PREFIXES)
        for element in root.findall(NS + "Prefix"):
            self.prefixes[element.get("name", "")] = element.get("IRI", "")
        for prefix, namespace in self.prefixes.items():
            if prefix and prefix not in STANDARD_PREFIXES:
                self.graph.bind(prefix, namespace)
        self.anonymous: dict[str, BNode] = {}
        self.unsupported: dict[str, int] = {}
        self.pending: list[tuple[Node, Node, Node]] = []

    # -- helpers ---------------------------------------------------------------------------

    def add(self, s: Node, p: Node, o: Node) -> None:
        """Adds a triple of the axiom being converted (see `ontology`)."""
        self.pending.append((s, p, o))

    def iri(self, element: ElementTree.Element) -> URIRef:
        """The IRI an entity element names: IRI (relative to the base) or abbreviatedIRI."""
        full = element.get("IRI")
        if full is not None:
            return URIRef(urljoin(self.base, full) if self.base and "://" not in full else full)
        short = element.get("abbreviatedIRI")
        if short is None and _local(element.tag) == "IRI":
            return URIRef(urljoin(self.base, (element.text or "").strip()))
        if short is None and _local(element.tag) == "AbbreviatedIRI":
            short = (element.text or "").strip()
        if short is None or ":" not in short:
            raise _Unsupported(_local(element.tag))
        prefix, local = short.split(":", 1)
        if prefix not in self.prefixes:
            raise QueryError("existence_error", f"OWL/XML: undeclared prefix {prefix!r} in {short!r}")
        return URIRef(self.prefixes[prefix] + local)

    def list(self, items: Iterable[Node]) -> Node:
        """An RDF collection of items (rdf:nil when empty)."""
        members = list(items)
        if not members:
            return RDF.nil
        head = cell = BNode()
        for i, member in enumerate(members):
            self.add(cell, RDF.first, member)
            rest = BNode() if i + 1 < len(members) else RDF.nil
            self.add(cell, RDF.rest, rest)
            cell = rest
        return head

    def children(self, element: ElementTree.Element) -> list[ElementTree.Element]:
        return [c for c in element if c.tag.startswith(NS) and _local(c.tag) != "Annotation"]

    def skip(self, construct: str) -> None:
        self.unsupported[construct] = self.unsupported.get(construct, 0) + 1

    # -- the document ----------------------------------------------------------------------

    def ontology(self, root: ElementTree.Element) -> None:
        """Converts every top-level element; one that uses an unsupported construct adds
        nothing (its triples are kept pending until it is converted whole)."""
        ontology_iri = root.get("ontologyIRI")
        subject: Node = URIRef(ontology_iri) if ontology_iri else BNode()
        self.graph.add((subject, RDF.type, OWL.Ontology))
        if root.get("versionIRI"):
            self.graph.add((subject, OWL.versionIRI, URIRef(root.get("versionIRI", ""))))
        for element in root:
            tag = _local(element.tag)
            if tag == "Prefix":
                continue
            self.pending = []
            try:
                if tag == "Import":
                    self.add(subject, OWL.imports, URIRef(urljoin(self.base, (element.text or "").strip())))
                elif tag == "Annotation":
                    self.add(subject, *self.annotation(element))
                else:
                    self.axiom(element)
            except _Unsupported as exc:
                self.skip(str(exc))
                continue
            except (IndexError, ValueError):
                self.skip(f"{tag} with missing or malformed operands")
                continue
            for triple in self.pending:
                self.graph.add(triple)

    def axiom(self, element: ElementTree.Element) -> None:
        tag = _local(element.tag)
        args = self.children(element)
        handler = _AXIOMS.get(tag)
        if handler is None:
            raise _Unsupported(tag)
        handler(self, element, args)

    # -- entities, expressions ------------------------------------------------------------------

    def entity(self, element: ElementTree.Element) -> Node:
        tag = _local(element.tag)
        if tag == "AnonymousIndividual":
            return self.anonymous.setdefault(element.get("nodeID", ""), BNode())
        if tag in ("Class", "Datatype", "ObjectProperty", "DataProperty", "AnnotationProperty",
                   "NamedIndividual", "IRI", "AbbreviatedIRI"):
            return self.iri(element)
        raise _Unsupported(tag)

    def individual(self, element: ElementTree.Element) -> Node:
        return self.entity(element)

    def property(self, element: ElementTree.Element) -> Node:
        if _local(element.tag) == "ObjectInverseOf":
            inverse = BNode()
            self.add(inverse, OWL.inverseOf, self.property(self.children(element)[0]))
            return inverse
        return self.entity(element)

    def literal(self, element: ElementTree.Element) -> Literal:
        text = element.text or ""
        language = element.get(XML_NS + "lang")
        datatype = element.get("datatypeIRI")
        if language:
            return Literal(text, lang=language)
        if datatype is None or datatype == str(RDF.PlainLiteral):
            return Literal(text)
        return Literal(text, datatype=URIRef(self.prefixed(datatype)))

    def prefixed(self, iri: str) -> str:
        """A datatypeIRI: a full IRI, or (as some writers do) prefix:local."""
        prefix, colon, local = iri.partition(":")
        if colon and not local.startswith("//") and prefix in self.prefixes:
            return self.prefixes[prefix] + local
        return iri

    def value(self, element: ElementTree.Element) -> Node:
        return self.literal(element) if _local(element.tag) == "Literal" else self.individual(element)

    def restriction(self, on: Node, key: URIRef, filler: Node) -> BNode:
        node = BNode()
        self.add(node, RDF.type, OWL.Restriction)
        self.add(node, OWL.onProperty, on)
        self.add(node, key, filler)
        return node

    def cardinality(self, element: ElementTree.Element, qualified: URIRef, plain: URIRef,
                    on_class: URIRef) -> BNode:
        args = self.children(element)
        count = Literal(int(element.get("cardinality", "0")), datatype=XSD.nonNegativeInteger)
        if len(args) > 1:
            node = self.restriction(self.property(args[0]), qualified, count)
            filler = self.cls(args[1]) if on_class == OWL.onClass else self.data_range(args[1])
            self.add(node, on_class, filler)
            return node
        return self.restriction(self.property(args[0]), plain, count)

    def cls(self, element: ElementTree.Element) -> Node:
        tag = _local(element.tag)
        args = self.children(element)
        if tag == "Class":
            return self.iri(element)
        if tag in ("ObjectIntersectionOf", "ObjectUnionOf", "ObjectOneOf"):
            node = BNode()
            self.add(node, RDF.type, OWL.Class)
            key = {"ObjectIntersectionOf": OWL.intersectionOf, "ObjectUnionOf": OWL.unionOf,
                   "ObjectOneOf": OWL.oneOf}[tag]
            convert: Callable[[ElementTree.Element], Node] = self.individual if tag == "ObjectOneOf" else self.cls
            self.add(node, key, self.list(convert(a) for a in args))
            return node
        if tag == "ObjectComplementOf":
            node = BNode()
            self.add(node, RDF.type, OWL.Class)
            self.add(node, OWL.complementOf, self.cls(args[0]))
            return node
        if tag in ("ObjectSomeValuesFrom", "ObjectAllValuesFrom"):
            key = OWL.someValuesFrom if tag == "ObjectSomeValuesFrom" else OWL.allValuesFrom
            return self.restriction(self.property(args[0]), key, self.cls(args[1]))
        if tag in ("DataSomeValuesFrom", "DataAllValuesFrom"):
            if len(args) != 2:
                raise _Unsupported(tag + " with several properties")
            key = OWL.someValuesFrom if tag == "DataSomeValuesFrom" else OWL.allValuesFrom
            return self.restriction(self.entity(args[0]), key, self.data_range(args[1]))
        if tag == "ObjectHasValue":
            return self.restriction(self.property(args[0]), OWL.hasValue, self.individual(args[1]))
        if tag == "DataHasValue":
            return self.restriction(self.entity(args[0]), OWL.hasValue, self.literal(args[1]))
        if tag == "ObjectHasSelf":
            return self.restriction(self.property(args[0]), OWL.hasSelf, Literal(True))
        for kind, (qualified, plain) in _CARDINALITIES.items():
            if tag == "Object" + kind:
                return self.cardinality(element, qualified, plain, OWL.onClass)
            if tag == "Data" + kind:
                return self.cardinality(element, qualified, plain, OWL.onDataRange)
        raise _Unsupported(tag)

    def data_range(self, element: ElementTree.Element) -> Node:
        tag = _local(element.tag)
        args = self.children(element)
        if tag == "Datatype":
            return self.iri(element)
        node = BNode()
        self.add(node, RDF.type, RDFS.Datatype)
        if tag in ("DataIntersectionOf", "DataUnionOf"):
            key = OWL.intersectionOf if tag == "DataIntersectionOf" else OWL.unionOf
            self.add(node, key, self.list(self.data_range(a) for a in args))
        elif tag == "DataComplementOf":
            self.add(node, OWL.datatypeComplementOf, self.data_range(args[0]))
        elif tag == "DataOneOf":
            self.add(node, OWL.oneOf, self.list(self.literal(a) for a in args))
        elif tag == "DatatypeRestriction":
            self.add(node, OWL.onDatatype, self.data_range(args[0]))
            facets = []
            for facet in args[1:]:
                restriction = BNode()
                self.add(restriction, URIRef(facet.get("facet", "")), self.literal(self.children(facet)[0]))
                facets.append(restriction)
            self.add(node, OWL.withRestrictions, self.list(facets))
        else:
            raise _Unsupported(tag)
        return node

    def annotation(self, element: ElementTree.Element) -> tuple[Node, Node]:
        prop, value = self.children(element)[:2]
        return self.entity(prop), self.annotation_value(value)

    def annotation_value(self, element: ElementTree.Element) -> Node:
        tag = _local(element.tag)
        if tag == "Literal":
            return self.literal(element)
        if tag in ("IRI", "AbbreviatedIRI", "AnonymousIndividual"):
            return self.entity(element)
        raise _Unsupported(tag)

    # -- SWRL ---------------------------------------------------------------------------------

    def rule(self, element: ElementTree.Element) -> None:
        imp = BNode()
        self.add(imp, RDF.type, SWRL.Imp)
        for annotation in element.findall(NS + "Annotation"):
            prop, value = self.annotation(annotation)
            self.add(imp, prop, value)
        for part, key in (("Body", SWRL.body), ("Head", SWRL.head)):
            atoms = element.find(NS + part)
            self.add(imp, key, self.list(self.atom(a) for a in self.children(atoms)) if atoms is not None
                     else RDF.nil)

    def atom(self, element: ElementTree.Element) -> Node:
        tag = _local(element.tag)
        args = self.children(element)
        node = BNode()
        if tag == "ClassAtom":
            self.add(node, RDF.type, SWRL.ClassAtom)
            self.add(node, SWRL.classPredicate, self.cls(args[0]))
            self.add(node, SWRL.argument1, self.atom_argument(args[1]))
        elif tag in ("ObjectPropertyAtom", "DataPropertyAtom"):
            kind = SWRL.IndividualPropertyAtom if tag == "ObjectPropertyAtom" else SWRL.DatavaluedPropertyAtom
            self.add(node, RDF.type, kind)
            self.add(node, SWRL.propertyPredicate, self.property(args[0]))
            self.add(node, SWRL.argument1, self.atom_argument(args[1]))
            self.add(node, SWRL.argument2, self.atom_argument(args[2]))
        elif tag in ("SameIndividualAtom", "DifferentIndividualsAtom"):
            self.add(node, RDF.type, SWRL.SameIndividualAtom if tag == "SameIndividualAtom"
                     else SWRL.DifferentIndividualsAtom)
            self.add(node, SWRL.argument1, self.atom_argument(args[0]))
            self.add(node, SWRL.argument2, self.atom_argument(args[1]))
        elif tag == "BuiltInAtom":
            self.add(node, RDF.type, SWRL.BuiltinAtom)
            self.add(node, SWRL.builtin, self.iri(element))
            self.add(node, SWRL.arguments, self.list(self.atom_argument(a) for a in args))
        else:
            raise _Unsupported(tag)
        return node

    def atom_argument(self, element: ElementTree.Element) -> Node:
        if _local(element.tag) == "Variable":
            variable = self.iri(element)
            self.add(variable, RDF.type, SWRL.Variable)
            return variable
        return self.value(element)


_CARDINALITIES = {
    "MinCardinality": (OWL.minQualifiedCardinality, OWL.minCardinality),
    "MaxCardinality": (OWL.maxQualifiedCardinality, OWL.maxCardinality),
    "ExactCardinality": (OWL.qualifiedCardinality, OWL.cardinality),
}

_DECLARED = {"Class": OWL.Class, "Datatype": RDFS.Datatype, "ObjectProperty": OWL.ObjectProperty,
             "DataProperty": OWL.DatatypeProperty, "AnnotationProperty": OWL.AnnotationProperty,
             "NamedIndividual": OWL.NamedIndividual}

_CHARACTERISTICS = {
    "FunctionalObjectProperty": OWL.FunctionalProperty,
    "FunctionalDataProperty": OWL.FunctionalProperty,
    "InverseFunctionalObjectProperty": OWL.InverseFunctionalProperty,
    "ReflexiveObjectProperty": OWL.ReflexiveProperty,
    "IrreflexiveObjectProperty": OWL.IrreflexiveProperty,
    "SymmetricObjectProperty": OWL.SymmetricProperty,
    "AsymmetricObjectProperty": OWL.AsymmetricProperty,
    "TransitiveObjectProperty": OWL.TransitiveProperty,
}

Args = list[ElementTree.Element]
Axiom = Callable[[_Converter, ElementTree.Element, Args], None]


def _declaration(c: _Converter, _: ElementTree.Element, args: Args) -> None:
    entity = args[0]
    kind = _DECLARED.get(_local(entity.tag))
    if kind is None:
        raise _Unsupported("Declaration of " + _local(entity.tag))
    c.add(c.iri(entity), RDF.type, kind)


def _sub_class(c: _Converter, _: ElementTree.Element, args: Args) -> None:
    c.add(c.cls(args[0]), RDFS.subClassOf, c.cls(args[1]))


def _pairwise(key: URIRef, convert: str) -> Axiom:
    """An n-ary axiom as a chain of binary triples (EquivalentClasses, SameIndividual, ...)."""
    def handler(c: _Converter, _: ElementTree.Element, args: Args) -> None:
        nodes = [getattr(c, convert)(a) for a in args]
        for a, b in zip(nodes, nodes[1:]):
            c.add(a, key, b)
    return handler


def _all_pairs(key: URIRef, convert: str, all_class: URIRef, members: URIRef) -> Axiom:
    """Disjointness: one triple for two operands, an owl:All... resource for more."""
    def handler(c: _Converter, _: ElementTree.Element, args: Args) -> None:
        nodes = [getattr(c, convert)(a) for a in args]
        if len(nodes) == 2:
            c.add(nodes[0], key, nodes[1])
        else:
            node = BNode()
            c.add(node, RDF.type, all_class)
            c.add(node, members, c.list(nodes))
    return handler


def _disjoint_union(c: _Converter, _: ElementTree.Element, args: Args) -> None:
    c.add(c.iri(args[0]), OWL.disjointUnionOf, c.list(c.cls(a) for a in args[1:]))


def _sub_property(c: _Converter, _: ElementTree.Element, args: Args) -> None:
    sub, sup = args
    if _local(sub.tag) == "ObjectPropertyChain":
        c.add(c.property(sup), OWL.propertyChainAxiom, c.list(c.property(p) for p in c.children(sub)))
    else:
        c.add(c.property(sub), RDFS.subPropertyOf, c.property(sup))


def _inverse(c: _Converter, _: ElementTree.Element, args: Args) -> None:
    c.add(c.property(args[0]), OWL.inverseOf, c.property(args[1]))


def _domain_range(key: URIRef, filler: str) -> Axiom:
    def handler(c: _Converter, _: ElementTree.Element, args: Args) -> None:
        c.add(c.property(args[0]), key, getattr(c, filler)(args[1]))
    return handler


def _characteristic(c: _Converter, element: ElementTree.Element, args: Args) -> None:
    c.add(c.property(args[0]), RDF.type, _CHARACTERISTICS[_local(element.tag)])


def _datatype_definition(c: _Converter, _: ElementTree.Element, args: Args) -> None:
    c.add(c.iri(args[0]), OWL.equivalentClass, c.data_range(args[1]))


def _has_key(c: _Converter, _: ElementTree.Element, args: Args) -> None:
    c.add(c.cls(args[0]), OWL.hasKey, c.list(c.property(p) for p in args[1:]))


def _different(c: _Converter, _: ElementTree.Element, args: Args) -> None:
    nodes = [c.individual(a) for a in args]
    if len(nodes) == 2:
        c.add(nodes[0], OWL.differentFrom, nodes[1])
    else:
        node = BNode()
        c.add(node, RDF.type, OWL.AllDifferent)
        c.add(node, OWL.members, c.list(nodes))


def _class_assertion(c: _Converter, _: ElementTree.Element, args: Args) -> None:
    c.add(c.individual(args[1]), RDF.type, c.cls(args[0]))


def _property_assertion(c: _Converter, _: ElementTree.Element, args: Args) -> None:
    prop, subject, value = args
    if _local(prop.tag) == "ObjectInverseOf":
        c.add(c.value(value), c.property(c.children(prop)[0]), c.individual(subject))
    else:
        c.add(c.individual(subject), c.property(prop), c.value(value))


def _negative_assertion(c: _Converter, _: ElementTree.Element, args: Args) -> None:
    prop, subject, value = args
    node = BNode()
    c.add(node, RDF.type, OWL.NegativePropertyAssertion)
    c.add(node, OWL.sourceIndividual, c.individual(subject))
    c.add(node, OWL.assertionProperty, c.property(prop))
    target = OWL.targetValue if _local(value.tag) == "Literal" else OWL.targetIndividual
    c.add(node, target, c.value(value))


def _annotation_assertion(c: _Converter, _: ElementTree.Element, args: Args) -> None:
    prop, subject, value = args
    c.add(c.entity(subject), c.entity(prop), c.annotation_value(value))


def _rule(c: _Converter, element: ElementTree.Element, _: Args) -> None:
    c.rule(element)


_AXIOMS: dict[str, Axiom] = {
    "Declaration": _declaration,
    "SubClassOf": _sub_class,
    "EquivalentClasses": _pairwise(OWL.equivalentClass, "cls"),
    "DisjointClasses": _all_pairs(OWL.disjointWith, "cls", OWL.AllDisjointClasses, OWL.members),
    "DisjointUnion": _disjoint_union,
    "SubObjectPropertyOf": _sub_property,
    "SubDataPropertyOf": _sub_property,
    "SubAnnotationPropertyOf": _sub_property,
    "EquivalentObjectProperties": _pairwise(OWL.equivalentProperty, "property"),
    "EquivalentDataProperties": _pairwise(OWL.equivalentProperty, "property"),
    "DisjointObjectProperties": _all_pairs(OWL.propertyDisjointWith, "property",
                                           OWL.AllDisjointProperties, OWL.members),
    "DisjointDataProperties": _all_pairs(OWL.propertyDisjointWith, "property",
                                         OWL.AllDisjointProperties, OWL.members),
    "InverseObjectProperties": _inverse,
    "ObjectPropertyDomain": _domain_range(RDFS.domain, "cls"),
    "ObjectPropertyRange": _domain_range(RDFS.range, "cls"),
    "DataPropertyDomain": _domain_range(RDFS.domain, "cls"),
    "DataPropertyRange": _domain_range(RDFS.range, "data_range"),
    "AnnotationPropertyDomain": _domain_range(RDFS.domain, "entity"),
    "AnnotationPropertyRange": _domain_range(RDFS.range, "entity"),
    "DatatypeDefinition": _datatype_definition,
    "HasKey": _has_key,
    "SameIndividual": _pairwise(OWL.sameAs, "individual"),
    "DifferentIndividuals": _different,
    "ClassAssertion": _class_assertion,
    "ObjectPropertyAssertion": _property_assertion,
    "DataPropertyAssertion": _property_assertion,
    "NegativeObjectPropertyAssertion": _negative_assertion,
    "NegativeDataPropertyAssertion": _negative_assertion,
    "AnnotationAssertion": _annotation_assertion,
    "DLSafeRule": _rule,
    **{name: _characteristic for name in _CHARACTERISTICS},
}

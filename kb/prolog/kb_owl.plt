/*  Tests of kb_owl.pl and kb_owl_rl.pl: OWL entailment and refutation.
*/
:- use_module(library(plunit)).
:- use_module(kb_api).

:- begin_tests(kb_owl).

:- include('kb_testing.plt').

%  holds/3 entails, triple/3 does not: the property rules.

test(inverse_property) :-
    fresh,
    tell("[triple(tracebot:partOf, owl:inverseOf, tracebot:hasPart), triple(a, tracebot:hasPart, b)]"),
    ask("holds(b, tracebot:partOf, a)", true),
    ask("triple(b, tracebot:partOf, a)", unknown),
    values("holds(X, tracebot:partOf, a)", 'X', Xs),
    maplist(iri, [b], Expected),
    assertion(Xs == Expected).
test(symmetric_property) :-
    fresh,
    tell("[has_type(tracebot:touches, owl:'SymmetricProperty'), triple(a, tracebot:touches, b)]"),
    ask("holds(b, tracebot:touches, a)", true).
test(transitive_property) :-
    fresh,
    tell("[has_type(tracebot:partOf, owl:'TransitiveProperty'), triple(a, tracebot:partOf, b), triple(b, tracebot:partOf, c), triple(c, tracebot:partOf, a)]"),
    ask("holds(a, tracebot:partOf, c)", true),
    values("holds(a, tracebot:partOf, X)", 'X', Xs),
    maplist(iri, [a, b, c], Expected),
    assertion(Xs == Expected).
test(property_chain) :-
    fresh,
    tell("[triple(tracebot:grandParentOf, owl:propertyChainAxiom, l1), triple(l1, rdf:first, tracebot:parentOf), triple(l1, rdf:rest, l2), triple(l2, rdf:first, tracebot:parentOf), triple(l2, rdf:rest, rdf:nil), triple(a, tracebot:parentOf, b), triple(b, tracebot:parentOf, c)]"),
    ask("holds(a, tracebot:grandParentOf, c)", true),
    ask("holds(a, tracebot:grandParentOf, b)", unknown).
test(sub_property_of_an_inverse) :-
    fresh,
    tell("[triple(tracebot:partOf, owl:inverseOf, tracebot:hasPart), triple(tracebot:hasHandle, rdfs:subPropertyOf, tracebot:hasPart), triple(cup, tracebot:hasHandle, h)]"),
    ask("holds(h, tracebot:partOf, cup)", true).
test(same_as_shares_facts) :-
    fresh,
    tell("[triple(c1, owl:sameAs, c2), triple(c2, owl:sameAs, c3), triple(c3, tracebot:hasColor, \"white\")]"),
    ask("holds(c1, tracebot:hasColor, \"white\")", true),
    ask("holds(c1, owl:sameAs, c3)", true),
    ask("triple(c1, tracebot:hasColor, \"white\")", unknown).
test(has_value_restriction) :-
    fresh,
    tell("[triple(r1, owl:onProperty, tracebot:hasColor), triple(r1, owl:hasValue, \"white\"), triple(tracebot:'WhiteThing', rdfs:subClassOf, r1), has_type(c1, tracebot:'WhiteThing')]"),
    ask("holds(c1, tracebot:hasColor, \"white\")", true),
    values("holds(c1, tracebot:hasColor, X)", 'X', Xs),
    assertion(Xs == ["white"]).

%  Refutation by OWL axioms.

test(negative_fact_of_an_inverse_refutes) :-
    fresh,
    tell("[triple(tracebot:partOf, owl:inverseOf, tracebot:hasPart), \\+ triple(a, tracebot:hasPart, b)]"),
    ask("holds(b, tracebot:partOf, a)", false),
    ask("triple(b, tracebot:partOf, a)", unknown).
test(disjoint_classes_refute_types) :-
    fresh,
    tell("[triple(tracebot:'Needle', owl:disjointWith, tracebot:'Canister'), triple(tracebot:'BigNeedle', rdfs:subClassOf, tracebot:'Needle'), has_type(n1, tracebot:'BigNeedle')]"),
    ask("has_type(n1, tracebot:'Canister')", false),
    ask("has_type(n1, tracebot:'Needle')", true),
    ask("has_type(n1, tracebot:'Tray')", unknown).
test(all_disjoint_classes_refute_types) :-
    fresh,
    tell("[has_type(x, owl:'AllDisjointClasses'), triple(x, owl:members, l1), triple(l1, rdf:first, tracebot:'A'), triple(l1, rdf:rest, l2), triple(l2, rdf:first, tracebot:'B'), triple(l2, rdf:rest, rdf:nil), has_type(i, tracebot:'A')]"),
    ask("has_type(i, tracebot:'B')", false).
test(complement_refutes_types) :-
    fresh,
    tell("[triple(tracebot:'Open', owl:equivalentClass, x), triple(x, owl:complementOf, tracebot:'Closed'), has_type(g, tracebot:'Closed')]"),
    ask("has_type(g, tracebot:'Open')", false).
test(max_cardinality_refutes_other_values) :-
    fresh,
    tell("[triple(r1, owl:onProperty, tracebot:hasLid), triple(r1, owl:maxCardinality, 1), has_type(c1, r1), triple(c1, tracebot:hasLid, lid1)]"),
    ask("holds(c1, tracebot:hasLid, lid2)", false),
    ask("holds(c1, tracebot:hasLid, lid1)", true),
    ask("holds(c2, tracebot:hasLid, lid2)", unknown).
test(functional_entailed_value_refutes_at_level_owl) :-
    fresh,
    tell("[has_type(tracebot:partOf, owl:'FunctionalProperty'), triple(tracebot:partOf, owl:inverseOf, tracebot:hasPart), triple(kit, tracebot:hasPart, n1)]"),
    ask("holds(n1, tracebot:partOf, tray)", false),
    ask("triple(n1, tracebot:partOf, tray)", unknown).

%  Entailment follows the terminology as told, now and as of before.

test(terminology_changes_take_effect_at_once) :-
    fresh,
    tell("triple(a, tracebot:hasPart, b)"),
    ask("holds(b, tracebot:partOf, a)", unknown),
    nb_getval(kb_test_tx, Before),
    tell("triple(tracebot:partOf, owl:inverseOf, tracebot:hasPart)"),
    ask("holds(b, tracebot:partOf, a)", true),
    ask_at("holds(b, tracebot:partOf, a)", Before, unknown),
    untell("triple(tracebot:partOf, owl:inverseOf, tracebot:hasPart)"),
    ask("holds(b, tracebot:partOf, a)", unknown).

:- end_tests(kb_owl).

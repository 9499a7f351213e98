/*  Tests of kb_term_triple.pl: triple/3, holds/3, has_type/2, rdf_list/2.
*/
:- use_module(library(plunit)).
:- use_module(kb_api).

:- begin_tests(kb_term_triple).

:- include('kb_testing.plt').

%  Three robots' canisters: c1 stored white, c2 refuted blue, c3 closed.

canisters :-
    fresh,
    tell("triple(c1, tracebot:hasColor, \"white\")"),
    tell("triple(c1, tracebot:holds, p1)"),
    tell("\\+ triple(c2, tracebot:hasColor, \"blue\")"),
    tell("triple(c3, tracebot:hasColor, \"red\")"),
    tell("closed(triple(c3, tracebot:hasColor, _))").

test(stored_fact_is_true) :-
    canisters,
    ask("triple(c1, tracebot:hasColor, \"white\")", true).
test(missing_fact_is_unknown) :-
    canisters,
    ask("triple(c1, tracebot:hasColor, \"green\")", unknown).
test(negative_fact_is_false) :-
    canisters,
    ask("triple(c2, tracebot:hasColor, \"blue\")", false).
test(closure_refutes_other_values) :-
    canisters,
    ask("triple(c3, tracebot:hasColor, \"green\")", false),
    ask("triple(c3, tracebot:hasColor, \"red\")", true).
test(closure_makes_pattern_false_not_unknown) :-
    canisters,
    ask("triple(c3, tracebot:hasColor, X), X = \"green\"", false),
    ask("triple(c1, tracebot:hasColor, X), X = \"green\"", unknown).
test(pattern_enumerates_solutions) :-
    canisters,
    values("triple(c1, P, O)", 'O', Os),
    iri(p1, P1),
    assertion(Os == ["white", P1]).
test(untell_makes_it_unknown) :-
    canisters,
    untell("triple(c1, tracebot:hasColor, \"white\")"),
    ask("triple(c1, tracebot:hasColor, \"white\")", unknown).
test(as_of_sees_the_past) :-
    canisters,
    nb_getval(kb_test_tx, Before),
    untell("triple(c1, tracebot:hasColor, \"white\")"),
    ask_at("triple(c1, tracebot:hasColor, \"white\")", Before, true).

%  RDFS entailment: a sub-property's fact and a sub-class's instance.

hierarchy :-
    fresh,
    tell("triple(tracebot:grips, rdfs:subPropertyOf, tracebot:touches)"),
    tell("triple(tracebot:'Canister', rdfs:subClassOf, dul:'Object')"),
    tell("triple(c1, tracebot:grips, p1)"),
    tell("has_type(c1, tracebot:'Canister')").

test(sub_property_fact_counts) :-
    hierarchy,
    ask("triple(c1, tracebot:touches, p1)", true).
test(sub_class_instance_counts) :-
    hierarchy,
    ask("has_type(c1, dul:'Object')", true),
    ask("triple(c1, rdf:type, dul:'Object')", true),
    ask("is_object(c1)", true).

%  A functional property with a known value refutes the others.

test(functional_property_refutes) :-
    fresh,
    tell("has_type(tracebot:hasWeight, owl:'FunctionalProperty')"),
    tell("triple(c1, tracebot:hasWeight, 5)"),
    ask("triple(c1, tracebot:hasWeight, 6)", false),
    ask("triple(c1, tracebot:hasWeight, 5.0)", true).

%  Values compare by value; comparison terms and units.

test(values_compare_by_value) :-
    fresh,
    tell("triple(c1, tracebot:hasWeight, 5)"),
    ask("triple(c1, tracebot:hasWeight, '5'^^xsd:int)", true),
    ask("triple(c1, tracebot:hasWeight, >(4))", true),
    ask("triple(c1, tracebot:hasWeight, <(4))", unknown).
test(units_convert) :-
    fresh,
    tell("holds(c1, tracebot:hasLength, cm(50))"),
    ask("holds(c1, tracebot:hasLength, m(0.5))", true),
    values("holds(c1, tracebot:hasLength, mm(X))", 'X', Xs),
    assertion(Xs =@= [500.0]).

%  Property wrappers.

test(transitive_wrapper_follows_chains) :-
    fresh,
    tell("triple(a, tracebot:partOf, b)"),
    tell("triple(b, tracebot:partOf, c)"),
    ask("triple(a, transitive(tracebot:partOf), c)", true),
    ask("triple(a, tracebot:partOf, c)", unknown),
    values("triple(a, reflexive(transitive(tracebot:partOf)), X)", 'X', Xs),
    maplist(iri, [a, b, c], Expected),
    assertion(Xs == Expected).

%  rdf_list/2 and type errors.

test(rdf_list_reads_a_collection) :-
    fresh,
    tell("[triple(l1, rdf:first, x), triple(l1, rdf:rest, l2), triple(l2, rdf:first, y), triple(l2, rdf:rest, rdf:nil)]"),
    values("rdf_list(l1, Xs)", 'Xs', [Xs]),
    maplist(iri, [x, y], Expected),
    assertion(Xs == Expected),
    ask("rdf_list(nowhere, Xs)", unknown).
test(literal_subject_is_a_type_error) :-
    fresh,
    refusal("triple(\"s\", p, o)", Type),
    assertion(Type == type_error).

%  Explanations name what decided the answer.

test(explanation_of_refutation_names_the_negative_fact) :-
    canisters,
    explained("triple(c2, tracebot:hasColor, \"blue\")", false, Because),
    assertion(( member(Item, Because), get_dict(negative_fact, Item, _) )).
test(explanation_of_unknown_names_the_missing_atom) :-
    canisters,
    explained("triple(c1, tracebot:hasColor, \"green\")", unknown, Because),
    assertion(( member(Item, Because), get_dict(missing, Item, _) )).

:- end_tests(kb_term_triple).

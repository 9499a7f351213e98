/*  Tests of kb_class_expr.pl: class expressions and definitions.
*/
:- use_module(library(plunit)).
:- use_module(kb_api).

:- begin_tests(kb_class_expr).

:- include('kb_testing.plt').

%  Kits: k1 holds a needle and a canister (closed), k2 holds a needle
%  (open), k3 holds nothing known.

kits :-
    fresh,
    tell("[has_type(n1, tracebot:'Needle'), has_type(c1, tracebot:'Canister'), triple(k1, tracebot:contains, n1), triple(k1, tracebot:contains, c1), closed(triple(k1, tracebot:contains, _)), triple(k2, tracebot:contains, n1), has_type(k1, tracebot:'Kit'), has_type(k2, tracebot:'Kit')]").

test(some_is_true_for_a_known_value) :-
    kits,
    ask("has_type(k1, some(tracebot:contains, tracebot:'Canister'))", true),
    ask("has_type(k2, some(tracebot:contains, tracebot:'Canister'))", unknown).
test(some_is_false_when_closed_and_none_qualifies) :-
    kits,
    ask("has_type(k1, some(tracebot:contains, tracebot:'Bottle'))", unknown),
    tell("\\+ has_type(n1, tracebot:'Bottle')"),
    tell("\\+ has_type(c1, tracebot:'Bottle')"),
    ask("has_type(k1, some(tracebot:contains, tracebot:'Bottle'))", false).
test(only_is_refuted_by_a_value_outside) :-
    kits,
    ask("has_type(k1, only(tracebot:contains, tracebot:'Needle'))", unknown),
    tell("\\+ has_type(c1, tracebot:'Needle')"),
    ask("has_type(k1, only(tracebot:contains, tracebot:'Needle'))", false).
test(only_is_true_only_when_the_values_are_closed) :-
    kits,
    ask("has_type(k2, only(tracebot:contains, tracebot:'Needle'))", unknown),
    ask("has_type(k3, only(tracebot:contains, tracebot:'Needle'))", unknown),
    tell("closed(triple(k2, tracebot:contains, _))"),
    ask("has_type(k2, only(tracebot:contains, tracebot:'Needle'))", true),
    tell("closed(triple(k3, tracebot:contains, _))"),
    ask("has_type(k3, only(tracebot:contains, tracebot:'Needle'))", true).
test(only_is_true_when_a_functional_value_is_known) :-
    kits,
    tell("[triple(tracebot:holdsOne, rdf:type, owl:'FunctionalProperty'), triple(k2, tracebot:holdsOne, n1), triple(k3, tracebot:holdsOne, c1)]"),
    ask("has_type(k2, only(tracebot:holdsOne, tracebot:'Needle'))", true),
    ask("has_type(k3, only(tracebot:holdsOne, tracebot:'Needle'))", unknown),
    ask("has_type(k1, only(tracebot:holdsOne, tracebot:'Needle'))", unknown),
    ask("triple(k2, tracebot:holdsOne, X), X == c1", false),
    ask("has_type(k2, max(1, tracebot:holdsOne, owl:'Thing'))", true).
test(cardinalities) :-
    kits,
    ask("has_type(k1, exactly(1, tracebot:contains, tracebot:'Needle'))", true),
    ask("has_type(k1, min(2, tracebot:contains, tracebot:'Needle'))", false),
    ask("has_type(k1, max(0, tracebot:contains, tracebot:'Canister'))", false),
    ask("has_type(k2, min(1, tracebot:contains, tracebot:'Needle'))", true),
    ask("has_type(k2, max(1, tracebot:contains, tracebot:'Needle'))", unknown),
    ask("has_type(k2, min(2, tracebot:contains, tracebot:'Needle'))", unknown).
%  k4 holds u1 and u2, neither typed: an unqualified cardinality (filler
%  owl:Thing, as the loaders write owl:maxCardinality without onClass)
%  counts them all.

test(unqualified_cardinalities_count_every_value) :-
    kits,
    tell("[triple(k4, tracebot:contains, u1), triple(k4, tracebot:contains, u2)]"),
    ask("has_type(k4, max(1, tracebot:contains, owl:'Thing'))", false),
    ask("has_type(k4, min(2, tracebot:contains, owl:'Thing'))", true),
    ask("has_type(k4, exactly(1, tracebot:contains, owl:'Thing'))", false),
    ask("has_type(k4, exactly(2, tracebot:contains, owl:'Thing'))", unknown),
    ask("has_type(k4, some(tracebot:contains, owl:'Thing'))", true),
    ask("has_type(k4, max(2, tracebot:contains, owl:'Thing'))", unknown),
    tell("closed(triple(k4, tracebot:contains, _))"),
    ask("has_type(k4, exactly(2, tracebot:contains, owl:'Thing'))", true),
    ask("has_type(k4, max(2, tracebot:contains, owl:'Thing'))", true),
    ask("has_type(k4, only(tracebot:contains, owl:'Thing'))", true),
    load([ definition(tracebot:'SingleKit', max(1, tracebot:contains, owl:'Thing')) ]),
    ask("has_type(k4, tracebot:'SingleKit')", false),
    tell("[triple(k5, tracebot:contains, \"a label\"), triple(k5, tracebot:contains, 3)]"),
    ask("has_type(k5, max(1, tracebot:contains, owl:'Thing'))", false).
test(boolean_combinations_are_kleene) :-
    kits,
    ask("has_type(k1, and([tracebot:'Kit', some(tracebot:contains, tracebot:'Needle')]))", true),
    ask("has_type(k3, or([tracebot:'Kit', tracebot:'Tray']))", unknown),
    ask("has_type(k1, or([tracebot:'Tray', tracebot:'Kit']))", true),
    ask("has_type(k1, not(tracebot:'Kit'))", false),
    ask("has_type(k1, value(tracebot:contains, n1))", true).
test(a_bad_expression_is_a_domain_error) :-
    kits,
    refusal("has_type(k1, frobnicate(tracebot:'Kit'))", Type),
    assertion(Type == domain_error).

%  A definition is sufficient and necessary.

test(a_definition_decides_membership_both_ways) :-
    kits,
    load([ definition(tracebot:'FullKit',
                      and([tracebot:'Kit', some(tracebot:contains, tracebot:'Canister')])) ]),
    tell("\\+ has_type(n1, tracebot:'Canister')"),
    tell("closed(triple(k2, tracebot:contains, _))"),
    ask("has_type(k1, tracebot:'FullKit')", true),
    ask("has_type(k2, tracebot:'FullKit')", false),
    ask("has_type(k3, tracebot:'FullKit')", unknown).

:- end_tests(kb_class_expr).

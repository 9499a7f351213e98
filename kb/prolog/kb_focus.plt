/*  Tests of kb_focus.pl: the decisive atoms of an undecided atom.
*/
:- use_module(library(plunit)).
:- use_module(kb_focus).
:- use_module(kb_model, [iri/2]).

:- begin_tests(kb_focus).

%  type(+X, +Class, -Atom): the class atom `triple(X, rdf:type, Class)`.

type(X, Class, triple(X, T, Class)) :-
    iri(rdf:type, T).

unknown(Atoms, r(unknown, 0.0-1.0Inf, Missing)) :-
    maplist([A, missing(A)]>>true, Atoms, Missing).

%  gaps(+Asked, +Results, -Items): decisive_gaps/2 of Label-Result pairs
%  whose branches all bound the asked arguments to Asked.

gaps(Asked, Pairs, Items) :-
    maplist([L-R, L-R-Asked]>>true, Pairs, Results),
    decisive_gaps(Results, Items).

test(a_rule_that_applies_gives_its_smallest_branch) :-
    % The guard holds (it is not missing); two branches, the second misses more.
    unknown([triple(s, about, a), triple(s, kind, k)], R1),
    unknown([triple(a1, p, _), triple(s, about, _), triple(s, kind, k)], R2),
    gaps([a1], ["Pre"-R1, "Pre"-R2], Items),
    assertion(Items == [rule("Pre", missing(triple(s, about, a))),
                        rule("Pre", missing(triple(s, kind, k)))]).
test(branches_that_ask_for_other_facts_are_both_minimal) :-
    % The told parameter's fluent is missing; or another parameter, whose fluent is known.
    unknown([triple(st, has_fluent, _), triple(_, about, can1)], R1),
    unknown([triple(g1, has_parameter, _)], R2),
    unknown([triple(g1, has_parameter, _), triple(st, has_fluent, _), triple(_, about, _)], R3),
    gaps([g1], ["Pre"-R1, "Pre"-R2, "Pre"-R3], Items),
    assertion(Items = [rule("Pre", missing(triple(g1, has_parameter, _))),
                       rule("Pre", missing(triple(st, has_fluent, _))),
                       rule("Pre", missing(triple(_, about, can1)))]).
test(rules_whose_guard_is_missing_are_left_out_when_another_applies) :-
    type(a1, 'OpenPack', G),
    unknown([G, triple(a1, verifiedBy, _)], R1),
    unknown([triple(a1, verifiedBy, _)], R2),
    gaps([a1], ["Success:OpenPack"-R1, "Success:Grasp"-R2], Items),
    assertion(Items = [rule("Success:Grasp", missing(triple(a1, verifiedBy, _)))]).
test(when_no_rule_applies_each_gives_its_guard) :-
    type(a1, 'OpenPack', G1),
    type(a1, 'Wash', G2),
    unknown([G1, triple(a1, verifiedBy, _), triple(_, result, true)], R1),
    unknown([G2, triple(a1, verifiedBy, _)], R2),
    gaps([a1], ["A"-R1, "B"-R2], Items),
    assertion(Items == [rule("A", missing(G1)), rule("B", missing(G2))]).
test(a_class_atom_of_another_individual_is_no_guard) :-
    type(v, 'Verification', G),
    unknown([G], R),
    gaps([a1], ["A"-R], Items),
    assertion(Items == [rule("A", missing(G))]).
test(false_and_true_results_count_for_nothing) :-
    unknown([triple(a1, p, o)], R),
    gaps([a1], ["A"-r(false, 0.0-1.0Inf, []), "B"-R], Items),
    assertion(Items == [rule("B", missing(triple(a1, p, o)))]).
test(variant_branches_give_one_atom) :-
    unknown([triple(_, about, a)], R1),
    unknown([triple(_, about, a)], R2),
    gaps([a1], ["A"-R1, "A"-R2], Items),
    assertion(Items = [rule("A", missing(triple(_, about, a)))]).
test(a_nested_gap_names_the_rule_and_the_nested_items) :-
    Nested = rule("Inner", missing(triple(c, result, true))),
    gaps([a1], ["Outer"-r(unknown, 0.0-1.0Inf, [undecided(p), Nested])], Items),
    assertion(Items == [rule("Outer"), Nested]).
test(an_open_question_guards_its_variable) :-
    % is_successful(A): the class atoms of A are guards, a known OpenPack's rule applies.
    type(A, 'Wash', G1),
    unknown([G1, triple(A, verifiedBy, _)], R1),
    unknown([triple(p1, verifiedBy, _)], R2),
    decisive_gaps(["Success:Wash"-R1-[A, true], "Success:OpenPack"-R2-[p1, true]], Items),
    assertion(Items = [rule("Success:OpenPack", missing(triple(p1, verifiedBy, _)))]),
    decisive_gaps(["Success:Wash"-R1-[A, true]], Guards),
    assertion(Guards = [rule("Success:Wash", missing(triple(V, _, 'Wash')))]),
    assertion(var(V)).
test(no_results_no_items) :-
    gaps([a1], [], Items),
    assertion(Items == []).

:- end_tests(kb_focus).

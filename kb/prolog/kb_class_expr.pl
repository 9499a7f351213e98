/*  TraceKB: class expressions and class definitions.
*/
:- module(kb_class_expr,
          [ eval_class/4,             % ?X, +Expression, +Ctx, -Result
            definition_result/5       % +S, +Class, +Expression, +Ctx, -Result
          ]).
:- use_module(library(lists)).
:- use_module(library(apply)).
:- use_module(library(error)).
:- use_module(kb_ctx, [fresh/2, universal/1]).
:- use_module(kb_memo, [memo/5]).
:- use_module(kb_eval, [eval/3]).
:- use_module(kb_model, [iri/2]).

/** <module> Class expressions

Membership in a class expression, three-valued (QUERY_LANGUAGE.md
section 5): `and/1`, `or/1`, `not/1`, `some/2`, `value/2`, `only/2` and
the cardinalities `min/3`, `max/3`, `exactly/3`, as SWRL rule atoms and
owl:equivalentClass definitions (kb_store:class_definition/2) write
them.  An expression is evaluated by evaluating the query it means
(`some(P, C)` is `holds(X, P, Y), has_type(Y, C)`), through eval/3, so
this module needs none of the term files: has_type/2 of a compound class
(kb_term_triple.pl) comes here, and the parts come back through the
evaluator.

A class definition is necessary as well as sufficient: definition_result/5
decides both whether an individual is a member (a rule for the class,
kb_swrl.pl) and whether it is not (kb_refute.pl).
*/

%! definition_result(+S, +Class, +Expression, +Ctx, -Result) is nondet.
%
%  S's membership in Class by its definition Expression, evaluated
%  three-valued once per ask for both questions.

definition_result(S, Class, Expression, C0, R) :-
    fresh(C0, C),
    memo(definition(S, Class), C, R1, eval_class(S, Expression, C, R1), R).

%! eval_class(?X, +Expression, +Ctx, -Result) is nondet.
%
%  Membership of X in a class expression, three-valued.  A class (an
%  IRI) is has_type/2 with OWL entailment.

eval_class(X, Class, C, R) :-
    atom(Class),
    !,
    eval(has_type(X, Class), C, R).
eval_class(X, and(Cs), C, R) :-
    !,
    maplist(type_goal(X), Cs, Goals),
    eval(Goals, C, R).
eval_class(X, or(Cs), C, R) :-
    !,
    member(Ci, Cs),
    eval(has_type(X, Ci), C, R).
eval_class(X, not(Class), C, R) :-
    !,
    eval(\+ has_type(X, Class), C, R).
eval_class(X, some(P, Class), C, R) :-
    !,
    member_goal(Y, Class, InClass),
    eval((holds(X, P, Y), InClass), C, R).
eval_class(X, value(P, V), C, R) :-
    !,
    eval(holds(X, P, V), C, R).
eval_class(X, only(P, Class), C, R) :-
    !,
    member_goal(Y, Class, InClass),
    eval(forall(holds(X, P, Y), InClass), C, R).
eval_class(X, Cardinality, C, r(T, I, Support)) :-
    cardinality(Cardinality, Min, Max, P, Class),
    !,
    universal(I),
    member_goal(Y, Class, InClass),
    fresh(C, C1),
    findall(Y-TY, eval((holds(X, P, Y), InClass), C1, r(TY, _, _)), Results),
    findall(Y, member(Y-true, Results), Ys0),
    sort(Ys0, Ys),
    length(Ys, N),
    (   complete(Results) -> Closed = true ; Closed = false ),
    cardinality_truth(N, Min, Max, Closed, T),
    Support = [cardinality(X, P, N)].
eval_class(_, Expression, _, _) :-
    domain_error(class_expression, Expression).

type_goal(X, Class, has_type(X, Class)).

%  complete(+Results): the known values are all there are, because the
%  residual result, the one for every value not known (its Y unbound), is
%  false: a closure, a functional property with a value, a max
%  cardinality its values fill (kb_term_triple.pl).

complete(Results) :-
    member(Y-false, Results),
    var(Y),
    !.

%  member_goal(?Y, +Class, -Goal): Goal asks whether the value Y is in
%  the filler Class of a restriction.  owl:Thing, the filler the ontology
%  loaders give a restriction without owl:onClass (an unqualified
%  cardinality), qualifies every value, typed or not, literals included:
%  an unqualified restriction counts them all.

member_goal(_, Class, true) :-
    iri(owl:'Thing', Class),
    !.
member_goal(Y, Class, has_type(Y, Class)).

cardinality(min(N, P, C), N, inf, P, C).
cardinality(max(N, P, C), 0, N, P, C).
cardinality(exactly(N, P, C), N, N, P, C).

cardinality_truth(N, _, Max, _, false) :- Max \== inf, N > Max, !.
cardinality_truth(N, Min, Max, _, true) :- N >= Min, Max == inf, !.
cardinality_truth(N, Min, Max, true, true) :- N >= Min, N =< Max, !.
cardinality_truth(N, Min, _, true, false) :- N < Min, !.
cardinality_truth(_, _, _, _, unknown).


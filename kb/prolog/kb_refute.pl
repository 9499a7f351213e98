/*  TraceKB: what refutes a ground atom.
*/
:- module(kb_refute,
          [ triple_false/6            % +Level, ?S, ?P, ?O, +Ctx, -Result
          ]).
:- use_module(library(lists)).
:- use_module(kb_terms, [same_value/2]).
:- use_module(kb_store, [stored/8, class_definition/2, has_negative/2,
                         has_negative_property/2]).
:- use_module(kb_model, [iri/2, subclass_of/3, subproperty_of/3]).
:- use_module(kb_expand).
:- use_module(kb_ctx, [ctx_view/2, ctx_scope/2, universal/1]).
:- use_module(kb_scope, [in_scope/3]).
:- use_module(kb_facts, [triple_true/5, closed_in_scope/6, functional_property/2]).
:- use_module(kb_memo, [nested/2]).
:- use_module(kb_owl_rl, [inverse_property/3]).
:- use_module(kb_owl, [owl_entailed/5, same_individual/3, max_restrictions/3, in_class/3,
                       disjoint_partners/3, disjoint_types/4]).
:- use_module(kb_class_expr, [definition_result/5]).

goal_expansion(G0, G) :- kb_goal_expansion(G0, G).

/** <module> Refutation: when a triple is false

A ground atom over stored facts is false only if its negation is
entailed (QUERY_LANGUAGE.md section 5): an explicit negative fact, a
local closure that leaves it out, a functional or max-cardinality
property that already has other values, a definition that is false for
it, or a disjoint class of a known type.  Open-world evaluation asks
this for every atom that is not true, for triple/3 and holds/3 alike
(Level `rdfs` or `owl`) and when completing a defined head
(kb_term_verification.pl), so it is one module the term files share.
*/

%! triple_false(+Level, ?S, ?P, ?O, +Ctx, -Result) is nondet.
%
%  triple(S, P, O) is refuted in Ctx, at Level `rdfs` (triple/3) or
%  `owl` (holds/3, also by the negative facts of an inverse or symmetric
%  property and by entailed functional values), as a false result
%  supported by what refutes it.  A negative fact refutes its instances
%  with unbound S, P or O too; the other reasons need a ground atom.

triple_false(_, S, P, O, C, r(false, Si-Un, [negative_fact(S, P1, O1, Si, Un, TF)])) :-
    ctx_view(C, View),
    ( atom(S) -> has_negative(S, View) ; true ),
    ctx_scope(C, Scope),
    negated_property(P, P1, View),
    ( var(S), atom(P1) -> has_negative_property(P1, View) ; true ),
    negated_object(P1, O, O1, View),
    stored(neg, S, P1, O1, Si, Un, TF, View),
    in_scope(Si, Un, Scope).
triple_false(owl, S, P, O, C, r(false, Si-Un, [negative_fact(O, Q, S, Si, Un, TF)])) :-
    atom(P),
    \+ iri(rdf:type, P),
    ctx_view(C, View),
    ( atom(O) -> has_negative(O, View) ; true ),
    ctx_scope(C, Scope),
    subproperty_of(P, P1, View),
    (   inverse_property(P1, Q, View)
    ;   typed(P1, owl:'SymmetricProperty', View),
        Q = P1
    ),
    stored(neg, O, Q, S, Si, Un, TF, View),
    in_scope(Si, Un, Scope).
triple_false(_, S, P, O, C, r(false, I, [closure(S, P, Si, Un, TF)])) :-
    nonvar(S), nonvar(P), nonvar(O),
    closed_in_scope(S, P, C, Si, Un, TF),
    \+ known_true(S, P, O, C),
    !,
    universal(I).
triple_false(L, S, P, O, C, r(false, I, [functional(P)|Sup])) :-
    nonvar(S), nonvar(P), nonvar(O),
    functional_property(P, C),
    functional_value(L, S, P, O2, C, Sup),
    \+ same_value(O, O2),
    ctx_view(C, View),
    \+ same_individual(O, O2, View),
    !,
    universal(I).

%  A max-cardinality restriction S is told a member of (`about exactly 1
%  Object`) that S already has as many known values for as it allows, in
%  its class, refutes any other value known to be in that class.

triple_false(L, S, P, O, C, r(false, I, [max_cardinality(S, P, N), fact(S, Type, R, Si, Un, TF)])) :-
    atom(S), atom(P), nonvar(O),
    \+ iri(rdf:type, P),
    ctx_view(C, View),
    max_restrictions(P, View, Restrictions),
    Restrictions \== [],
    iri(rdf:type, Type),
    member(max(R, N, Class), Restrictions),
    triple_true(S, Type, R, C, r(true, _, [fact(_, _, _, Si, Un, TF)])),
    in_class(O, Class, C),
    findall(Y, ( functional_value(L, S, P, Y, C, _), in_class(Y, Class, C) ), Ys0),
    sort(Ys0, Ys),
    length(Ys, Known),
    Known >= N,
    \+ ( member(Y, Ys), ( same_value(O, Y) ; same_individual(O, Y, View) ) ),
    !,
    universal(I).

%  An equivalent-class definition is necessary as well as sufficient, so a
%  definition that is false for S refutes S's membership.

triple_false(_, S, P, O, C, r(false, I, [rule(definition(O))|Support])) :-
    nonvar(S), atom(O),
    iri(rdf:type, P),
    class_definition(O, Expression),
    nested(not(S-P-O), definition_result(S, O, Expression, C, r(false, _, Support))),
    !,
    universal(I).
triple_false(_, S, P, O, C, r(false, I, [disjoint(O, T), fact(S, P, T, Si, Un, TF)])) :-
    nonvar(S), atom(O),
    iri(rdf:type, P),
    ctx_view(C, View),
    disjoint_partners(O, View, Partners),
    Partners \== [],
    stored(pos, S, P, T, Si, Un, TF, View),
    T \== O,
    atom(T),
    disjoint_types(T, O, Partners, View),
    !,
    universal(I).


%  known_true(+S, +P, +O, +Ctx): a stored or entailed fact, rules aside.
%  A closure never refutes one, at either level: triple/3 not seeing an
%  entailed fact leaves it unknown, not false.

known_true(S, P, O, C) :-
    triple_true(S, P, O, C, _),
    !.
known_true(S, P, O, C) :-
    once(owl_entailed(S, P, O, C, _)).

%  The values that make a functional property's other values false: the
%  stored ones and, at level owl, the entailed ones.

functional_value(_, S, P, O, C, [fact(S, P, O, Si, Un, TF)]) :-
    triple_true(S, P, O, C, r(true, Si-Un, [fact(_, _, _, _, _, TF)])).
functional_value(owl, S, P, O, C, Sup) :-
    owl_entailed(S, P, O, C, r(true, _, Sup)).

negated_property(P, P, _) :-
    var(P),
    !.
negated_property(P, Super, View) :-
    subproperty_of(P, Super, View).

negated_object(P, O, Super, View) :-
    atom(O),
    iri(rdf:type, P),
    !,
    subclass_of(O, Super, View).
negated_object(_, O, O, _).


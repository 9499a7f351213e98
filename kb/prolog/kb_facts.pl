/*  TraceKB: the stored facts an atom matches in a context.
*/
:- module(kb_facts,
          [ triple_true/5,            % ?S, ?P, ?O, +Ctx, -Result
            closed_in_scope/6,        % +S, +P, +Ctx, -Since, -Until, -Told
            functional_property/2,    % +P, +Ctx
            boolean_property/2,       % +P, +Ctx
            normalise_object/4,       % +P, +O0, +Ctx, -O
            check_resource/1,         % @Term
            typed/3,                  % ?X, +Class, +View
            rdf_list_items/3          % +Head, +View, -Items
          ]).
:- use_module(library(error)).
:- use_module(kb_syntax).
:- use_module(kb_terms, [literal_value/2, xsd/2]).
:- use_module(kb_store, [stored/8]).
:- use_module(kb_model, [iri/2, subclass_of/3, subproperty_of/3]).
:- use_module(kb_expand).
:- use_module(kb_ctx, [ctx_view/2, ctx_scope/2]).
:- use_module(kb_scope, [in_scope/3]).

goal_expansion(G0, G) :- kb_goal_expansion(G0, G).

/** <module> Stored facts in a context

The layer between the store (kb_store.pl) and the evaluator: what the
told facts say in a context's view and scope, before any rule or OWL
axiom adds to them.  triple_true/5 is the one lookup every positive
result starts from (triple/3 and holds/3, OWL entailment, rule bodies),
so it is kept apart from all of them: the term files, kb_owl.pl and
kb_refute.pl each build on it without needing each other.

RDFS entailment is part of the lookup: a fact of a sub-property counts
for the property, and `rdf:type` with a known class also matches the
instances of its sub-classes (kb_model.pl).  Objects compare by value:
numbers and numeric literals, and the comparison terms `=(V) <(V) =<(V)
>(V) >=(V)` of QUERY_LANGUAGE.md section 1.
*/

%! triple_true(?S, ?P, ?O, +Ctx, -Result) is nondet.
%
%  A stored fact matching triple(S, P, O) in Ctx's view and scope, as a
%  true result supported by the fact.

triple_true(S, P, O, C, r(true, Si-Un, [fact(S, P1, O1, Si, Un, TF)])) :-
    ctx_view(C, View),
    ctx_scope(C, Scope),
    lookup_property(P, P1, View),
    lookup_object(P1, O, O1, Test, View),
    stored(pos, S, P1, O1, Si, Un, TF, View),
    (   Test == true -> true ; object_test(Test, O1) ),   % a call a solution less
    in_scope(Si, Un, Scope).

lookup_property(P, P, _) :-
    var(P),
    !.
lookup_property(P, P1, View) :-
    subproperty_of(P1, P, View).

%  lookup_object(+P, +O, -O1, -Test, +View): O1 is the stored object to
%  look up, Test what it must pass.  rdf:type with a known class also
%  matches instances of sub-classes; values compare by value.

lookup_object(_, O, O, true, _) :-
    var(O),
    !.
lookup_object(P, O, O1, true, View) :-
    atom(O),
    iri(rdf:type, P),
    !,
    subclass_of(O1, O, View).
lookup_object(_, O, _, Test, _) :-
    value_pattern(O, Test),
    !.
lookup_object(_, O, O, true, _).

%  Objects compared by value: numbers and numeric literals, and the
%  comparison terms =(V) <(V) =<(V) >(V) >=(V).

value_pattern(O, =:=(V)) :-
    literal_value(O, V),
    !.
value_pattern(Cmp, Test) :-
    compound(Cmp),
    compound_name_arguments(Cmp, Op, [V0]),
    comparison_op(Op, Test0),
    literal_value(V0, V),
    !,
    Test =.. [Test0, V].

comparison_op(=,  =:=).
comparison_op(<,  <).
comparison_op(=<, =<).
comparison_op(>,  >).
comparison_op(>=, >=).

object_test(true, _) :- !.
object_test(Test, O) :-
    literal_value(O, V),
    Test =.. [Op, Ref],
    Goal =.. [Op, V, Ref],
    call(Goal).

%! closed_in_scope(+S, +P, +Ctx, -Since, -Until, -Told) is semidet.
%
%  A local closure of S and P (`kb_project(closed(triple(S, P, _)))`)
%  holds in Ctx's scope.

closed_in_scope(S, P, C, Si, Un, TF) :-
    ctx_view(C, View),
    ctx_scope(C, Scope),
    stored(closed, S, P, -, Si, Un, TF, View),
    in_scope(Si, Un, Scope),
    !.

%! functional_property(+P, +Ctx) is semidet.
%
%  P is told an owl:FunctionalProperty.

functional_property(P, C) :-
    ctx_view(C, View),
    iri(rdf:type, Type),
    iri(owl:'FunctionalProperty', FP),
    stored(pos, P, Type, FP, _, _, _, View),
    !.

%! check_resource(@Term) is det.
%
%  Term is a variable or a resource (an atom); a type error otherwise.

check_resource(X) :-
    (   var(X) -> true
    ;   atom(X) -> true
    ;   type_error(resource, X)
    ).


%! normalise_object(+P, +O0, +Ctx, -O) is det.
%
%  `true`/`false` in object position of a data property are booleans.

normalise_object(P, O, C, B^^T) :-
    atom(P),
    (O == true ; O == false),
    boolean_property(P, C),
    !,
    B = O,
    xsd(boolean, T).
normalise_object(_, O, _, O).

%! boolean_property(+P, +Ctx) is semidet.
%
%  P's range is xsd:boolean, or P is an owl:DatatypeProperty.

boolean_property(P, C) :-
    ctx_view(C, View),
    (   iri(rdfs:range, Range), xsd(boolean, Bool),
        stored(pos, P, Range, Bool, _, _, _, View)
    ->  true
    ;   iri(rdf:type, Type), iri(owl:'DatatypeProperty', DP),
        stored(pos, P, Type, DP, _, _, _, View)
    ).

%! typed(?X, +Class, +View) is nondet.
%
%  X is told of type Class (a prefixed name or an IRI), no sub-classes;
%  expanded at compile time where Class is constant (kb_expand.pl).

typed(X, Class0, V) :-
    iri(Class0, Class),
    iri(rdf:type, T),
    stored(pos, X, T, Class, _, _, _, V).


%! rdf_list_items(+Head, +View, -Items) is semidet.
%
%  Items are the members of the RDF collection Head.

rdf_list_items(L, _, []) :-
    iri(rdf:nil, L),
    !.
rdf_list_items(L, View, [X|Xs]) :-
    atom(L),
    iri(rdf:first, First),
    iri(rdf:rest, Rest),
    stored(pos, L, First, X, _, _, _, View),
    !,
    stored(pos, L, Rest, Next, _, _, _, View),
    !,
    rdf_list_items(Next, View, Xs).


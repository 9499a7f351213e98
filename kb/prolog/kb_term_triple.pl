/*  TraceKB: the terms triple/3, holds/3, has_type/2 and rdf_list/2.
*/
:- module(kb_term_triple,
          [ unit_value/3              % @Term, -Factor, -Value
          ]).
:- use_module(library(lists)).
:- use_module(library(apply)).
:- use_module(library(solution_sequences)).
:- use_module(kb_terms, [literal_value/2]).
:- use_module(kb_model, [iri/2, subclass_of/3]).
:- use_module(kb_expand).
:- use_module(kb_ctx, [ctx_view/2, found/1, wanting_true/2, universal/1]).
:- use_module(kb_memo, [remembered/5, deriving/0]).
:- use_module(kb_validation, [gmp/0, unvalidated_verdict/3]).
:- use_module(kb_facts, [triple_true/5, closed_in_scope/6, check_resource/1,
                         normalise_object/4, rdf_list_items/3]).
:- use_module(kb_owl, [owl_entailed/5]).
:- use_module(kb_refute, [triple_false/6]).
:- use_module(kb_swrl, [derived/6, derivable/3, rule_gaps/5]).
:- use_module(kb_class_expr, [eval_class/4]).
:- use_module(kb_term_verification, [completed_atom/4, eval_completed/5]).
:- use_module(kb_eval, [builtin_result/3]).

goal_expansion(G0, G) :- kb_goal_expansion(G0, G).

/** <module> Triples: triple/3, holds/3, has_type/2, rdf_list/2

The core terms of QUERY_LANGUAGE.md section 2 as a term file: the atoms
over stored facts, three-valued.  triple/3 answers the stored facts plus
RDFS entailment (sub-properties, `rdf:type` through sub-classes: level
`rdfs`); holds/3 and has_type/2 add OWL entailment (level `owl`,
kb_owl.pl).  Both add rule heads (kb_swrl.pl) and complete defined heads
(kb_term_verification.pl).  An atom yields its true instances, then,
unless a true solution is known, its refuted instances (kb_refute.pl)
and one residual standing for every other candidate: false under a
local closure, unknown otherwise, with what rule bodies miss when
explaining.  A decided ground atom yields no residual.

Property wrappers (transitive/1, reflexive/1, include_parents/1, as in
KnowRob), unit terms in holds/3 (`cm(X)`) and class expressions in
has_type/2 (kb_class_expr.pl) are read here too.
*/

:- multifile
    kb_eval:term_goal/2,
    kb_eval:term_eval/3.

kb_eval:term_goal(triple(_, _, _), []).
kb_eval:term_goal(holds(_, _, _), []).
kb_eval:term_goal(has_type(_, _), []).
kb_eval:term_goal(rdf_list(_, _), []).

kb_eval:term_eval(triple(S, P, O), C, R) :-
    eval_triple(S, P, O, C, R).
kb_eval:term_eval(holds(S, P, O), C, R) :-
    eval_holds(S, P, O, C, R).
kb_eval:term_eval(has_type(X, Class), C, R) :-
    eval_has_type(X, Class, C, R).
kb_eval:term_eval(rdf_list(L, Xs), C, R) :-
    eval_rdf_list(L, Xs, C, R).

eval_holds(S, P, O, C, R) :-
    compound(O),
    unit_value(O, Factor, V),
    !,
    eval_in_unit(S, P, Factor, V, C, R).
eval_holds(S, P, O, C, R) :-
    eval_property(owl, S, P, O, C, R).

eval_has_type(X, Class, C, R) :-
    compound(Class),
    !,
    eval_class(X, Class, C, R).
eval_has_type(X, Class, C, R) :-
    iri(rdf:type, Type),
    eval_property(owl, X, Type, Class, C, R).

%  rdf_list(+Head, -Items): an RDF collection, unknown when Head is none.

eval_rdf_list(L, Xs, C, R) :-
    ctx_view(C, View),
    (   rdf_list_items(L, View, Xs0)
    ->  builtin_result(Xs = Xs0, C, R)
    ;   universal(I),
        R = r(unknown, I, [missing(rdf_list(L, Xs))])
    ).

%  triple/3: stored facts plus sub-properties and rdf:type through
%  sub-classes (level `rdfs`); holds/3, has_type/2 and rule bodies add OWL
%  entailment (level `owl`).  Both add rule heads.  A decided ground atom
%  yields no residual.

eval_triple(S, P, O, C, R) :-
    eval_property(rdfs, S, P, O, C, R).

eval_property(_, S, Wrapper, O, C, R) :-
    nonvar(Wrapper),
    property_wrapper(Wrapper),
    !,
    eval_wrapped(Wrapper, S, O, C, R).
eval_property(_, S, P, O0, C, R) :-
    atom(P), nonvar(S),
    completed_atom(P, O0, C, O),
    !,
    check_resource(S),
    (   atom(S)
    ->  remembered(completed-S-P-O, C, R1, eval_completed(S, P, O, C, R1), R)
    ;   eval_completed(S, P, O, C, R)
    ).
%  In GMP mode a rule body does not take the result of a verification
%  whose learned model is not validated (kb_validation.pl): unknown, and
%  why, also for a verification an open body atom finds.  triple/3 and
%  holds/3 asked directly still read it as told.

eval_property(owl, S, P, O0, C, R) :-
    atom(P),
    iri(tracebot:hasVerificationResult, P),
    deriving,
    gmp,
    !,
    (   atom(S)
    ->  (   unvalidated_verdict(S, C, Digest)
        ->  universal(I), R = r(unknown, I, [unvalidated(S, Digest)])
        ;   eval_stored(owl, S, P, O0, C, R)
        )
    ;   eval_stored(owl, S, P, O0, C, R0),
        (   atom(S), unvalidated_verdict(S, C, Digest)
        ->  universal(I), R = r(unknown, I, [unvalidated(S, Digest)])
        ;   R = R0
        )
    ).
eval_property(L, S, P, O0, C, R) :-
    eval_stored(L, S, P, O0, C, R).

eval_stored(L, S, P, O0, C, R) :-
    check_resource(S),
    check_resource(P),
    normalise_object(P, O0, C, O),
    (   ground(S-P-O)
    ->  (   derivable(P, O, C)
        ->  remembered(L-S-P-O, C, R1, ground_property(L, S, P, O, O0, C, R1), R)
        ;   ground_property(L, S, P, O, O0, C, R)
        )
    ;   (   triple_true(S, P, O, C, R)
        ;   derived_true(S, P, O, C, R)
        ;   L == owl,
            owl_entailed(S, P, O, C, R),
            \+ triple_true(S, P, O, C, _)
        ;   \+ found(C),
            (   triple_false(L, S, P, O, C, R)
            ;   triple_residual(L, S, P, O0, C, R)
            )
        )
    ).

ground_property(L, S, P, O, O0, C, R) :-
    (   triple_true(S, P, O, C, R)
    *-> true
    ;   once(derived_true(S, P, O, C, R))
    ->  true
    ;   L == owl,
        once(owl_entailed(S, P, O, C, R))
    ->  true
    ;   triple_false(L, S, P, O, C, R)
    *-> true
    ;   triple_residual(L, S, P, O0, C, R)
    ).

%  Only true derivations are wanted here, so the rule bodies are evaluated
%  as if a true solution were known already: an unknown part of a body
%  ends it instead of asking whether the rest is false.

derived_true(S, P, O, C, r(true, I, [rule(Label)|Support])) :-
    wanting_true(C, C1),
    derived(S, P, O, C1, Label, r(true, I, Support)).

%  Property wrappers, as in KnowRob: transitive(P) follows chains of P,
%  reflexive(P) adds S itself, include_parents(P) adds the super-classes
%  of each value.  They nest, each wrapping the relation inside it, so
%  `transitive(reflexive(P))` is P's reflexive-transitive closure.  They
%  yield true instances and an unknown residual.

property_wrapper(transitive(_)).
property_wrapper(reflexive(_)).
property_wrapper(include_parents(_)).

eval_wrapped(Wrapper, S, O, C, R) :-
    (   wrapped_true(Wrapper, S, O, C, R)
    ;   \+ found(C),
        universal(I),
        R = r(unknown, I, [missing(triple(S, Wrapper, O))])
    ).

%  wrapped_true(+Relation, ?S, ?O, +Ctx, -Result): S and O are related by
%  Relation, a property or a wrapper around one.

wrapped_true(P, S, O, C, R) :-
    (   var(P) ; \+ property_wrapper(P) ),
    !,
    check_resource(P),
    triple_true(S, P, O, C, R).
wrapped_true(transitive(W), S, O, C, r(true, I, Support)) :-
    (   nonvar(S)
    ->  chain(W, S, O, C, [S], Support)
    ;   distinct(S, ( wrapped_true(W, S, _, C, _) ; nonvar(O), S = O )),
        chain(W, S, O, C, [S], Support)
    ),
    universal(I).
wrapped_true(reflexive(W), S, O, C, R) :-
    (   ( nonvar(S) ; nonvar(O) ),
        S = O,
        universal(I),
        R = r(true, I, [reflexive(W, S)])
    ;   wrapped_true(W, S, O, C, R)
    ).
wrapped_true(include_parents(W), S, O, C, r(true, I, Sup)) :-
    wrapped_true(W, S, O1, C, r(true, I, Sup)),
    atom(O1),
    ctx_view(C, View),
    subclass_of(O1, O, View).

%  chain(+W, +S, ?O, +Ctx, +Seen, -Support): O is reached from S in one or
%  more W-steps; a step back to a resource already seen ends the walk.

chain(W, S, O, C, Seen, Support) :-
    wrapped_true(W, S, O1, C, r(true, _, Sup1)),
    atom(O1),
    (   O = O1,
        Support = Sup1
    ;   \+ memberchk(O1, Seen),
        chain(W, O1, O, C, [O1|Seen], Sup2),
        append(Sup1, Sup2, Support)
    ).

%  A closure makes the other candidates false, unless triple/3 leaves out
%  an entailed one.  So does what refutes any other value, one not known
%  (kb_refute.pl, asked for a value no fact names): a functional property
%  with a known value, a max cardinality its known values fill.  Then
%  the known values are all there are (`only(P, C)` can be true).

triple_residual(L, S, P, O, C, R) :-
    universal(I),
    (   nonvar(S), nonvar(P),
        closed_in_scope(S, P, C, Si, Un, TF),
        \+ ( L == rdfs, owl_entailed(S, P, O, C, _) )
    ->  R = r(false, I, [closure(S, P, Si, Un, TF)])
    ;   var(O), atom(S), atom(P),
        once(triple_false(L, S, P, '$kb_other_value', C, r(false, _, Support)))
    ->  R = r(false, I, Support)
    ;   rule_gaps(S, P, O, C, Gaps),
        R = r(unknown, I, [missing(triple(S, P, O))|Gaps])
    ).

%! unit_value(@Term, -Factor, -Value) is semidet.
%
%  Term is a quantity such as `cm(5)` or `m(X)`: Value in a unit that is
%  Factor times the SI base unit in which numbers are stored.

unit_value(Term, Factor, Value) :-
    compound(Term),
    compound_name_arguments(Term, Unit, [Value]),
    unit(Unit, Factor),
    (   var(Value) -> true ; literal_value(Value, _) ).

unit(m, 1).     unit(cm, 0.01).   unit(mm, 0.001).  unit(km, 1000).
unit(kg, 1).    unit(g, 0.001).   unit(mg, 0.000001).
unit(s, 1).     unit(ms, 0.001).  unit(min, 60).    unit(h, 3600).
unit(n, 1).     unit(l, 0.001).   unit(ml, 0.000001).

%  holds(S, P, cm(X)) reads a stored number (SI) in centimetres; with X
%  bound it compares by value.

eval_in_unit(S, P, Factor, V, C, R) :-
    nonvar(V),
    !,
    literal_value(V, N),
    SI is N * Factor,
    eval_property(owl, S, P, =(SI), C, R).
eval_in_unit(S, P, Factor, V, C, R) :-
    eval_property(owl, S, P, X, C, R),
    (   R = r(true, _, _)
    ->  literal_value(X, N),
        V is round(N / Factor * 1.0e9) / 1.0e9
    ;   true
    ).

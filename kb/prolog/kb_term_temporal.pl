/*  TraceKB: events in time: occurs/1, event_interval/3, Allen relations.
*/
:- module(kb_term_temporal, []).
:- use_module(library(solution_sequences)).
:- use_module(kb_syntax).
:- use_module(kb_store, [stored/8]).
:- use_module(kb_model, [iri/2]).
:- use_module(kb_expand).
:- use_module(kb_ctx, [ctx_view/2, ctx_scope/2, with_scope/3, universal/1]).
:- use_module(kb_scope, [time_value/2, event_bounds/4]).
:- use_module(kb_eval, [eval/3]).

goal_expansion(G0, G) :- kb_goal_expansion(G0, G).

/** <module> Events: occurs/1, event_interval/3 and Allen relations

The temporal terms of QUERY_LANGUAGE.md section 3 as a term file.  An
event's interval is dul:hasTimeInterval with soma:hasIntervalBegin/End,
as in KnowRob (kb_scope:event_bounds/4); a missing end means the event
is still going on.  `occurs(E)` is true in a scope its interval overlaps,
endpoints included; `event_interval(E, B, U)` reads the interval's
triples in any scope; the Allen relations (`interval_before/2`,
`interval_meets/2`, ...) compare events or `[Begin, End]` intervals with
KnowRob's definitions (meets is not before), unknown when an interval is
not known.  The scope operators themselves are kb_scope.pl's.
*/

:- multifile
    kb_eval:term_goal/2,
    kb_eval:term_eval/3.

kb_eval:term_goal(occurs(_), []).
kb_eval:term_goal(event_interval(_, _, _), []).

kb_eval:term_eval(occurs(E), C, R) :-
    eval_occurs(E, C, R).
kb_eval:term_eval(event_interval(E, S, U), C, R) :-
    eval_event_interval(E, S, U, C, R).

eval_event_interval(E, S, U, C, R) :-
    iri(dul:hasTimeInterval, HasI),
    iri(soma:hasIntervalBegin, HasB),
    iri(soma:hasIntervalEnd, HasE),
    with_scope(C, any, C1),
    eval((triple(E, HasI, I), triple(I, HasB, S), triple(I, HasE, U)), C1, R).

eval_occurs(E, C, R) :-
    ctx_view(C, View),
    iri(dul:hasTimeInterval, HasI),
    (   var(E)
    ->  distinct(E, stored(pos, E, HasI, _, _, _, _, View))
    ;   true
    ),
    (   event_bounds(E, C, B, U0), number(B)
    ->  ( var(U0) -> U = 1.0Inf ; U = U0 ),
        ctx_scope(C, Scope),
        occurs_result(Scope, E, B, U, R)
    ;   universal(I),
        R = r(unknown, I, [missing(occurs(E))])
    ).

occurs_result(any, E, B, U, r(true, B-U, [event_interval(E, B, U)])) :- !.
occurs_result(cover(S, T), E, B, U, r(Truth, B-U, [event_interval(E, B, U)])) :-
    (   B =< T, U >= S
    ->  Truth = true
    ;   Truth = false
    ).

%  Allen relations over events or [Begin, End] intervals: allen_(Name,
%  Relation) becomes the hook clauses of the term Name/2, so each
%  relation is found by its functor.

term_expansion(allen_(Name, Rel),
               [ kb_eval:term_goal(G, []),
                 (kb_eval:term_eval(G, C, R) :- eval_allen(Rel, G, C, R))
               ]) :-
    functor(G, Name, 2).

allen_(interval_before,   before).
allen_(interval_after,    after).
allen_(interval_meets,    meets).
allen_(interval_met_by,   met_by).
allen_(interval_overlaps, overlaps).
allen_(interval_overlapped_by, overlapped_by).
allen_(interval_starts,   starts).
allen_(interval_started_by, started_by).
allen_(interval_during,   during).
allen_(interval_contains, contains).
allen_(interval_finishes, finishes).
allen_(interval_finished_by, finished_by).
allen_(interval_equals,   equals).

eval_allen(Rel, G, C, R) :-
    arg(1, G, A),
    arg(2, G, B),
    universal(I),
    (   allen_interval(A, C, IA),
        allen_interval(B, C, IB)
    ->  (   allen_holds(Rel, IA, IB)
        ->  R = r(true, I, [allen(Rel, IA, IB)])
        ;   R = r(false, I, [allen(Rel, IA, IB)])
        )
    ;   R = r(unknown, I, [missing(G)])
    ).

allen_holds(before, _-E1, B2-_) :- E1 < B2.
allen_holds(after, B1-_, _-E2) :- B1 > E2.
allen_holds(meets, _-E1, B2-_) :- E1 =:= B2.
allen_holds(met_by, B1-_, _-E2) :- B1 =:= E2.
allen_holds(overlaps, B1-E1, B2-E2) :- B1 < B2, E1 > B2, E1 < E2.
allen_holds(overlapped_by, I1, I2) :- allen_holds(overlaps, I2, I1).
allen_holds(starts, B1-E1, B2-E2) :- B1 =:= B2, E1 < E2.
allen_holds(started_by, I1, I2) :- allen_holds(starts, I2, I1).
allen_holds(during, B1-E1, B2-E2) :- B1 >= B2, E1 =< E2.
allen_holds(contains, I1, I2) :- allen_holds(during, I2, I1).
allen_holds(finishes, B1-E1, B2-E2) :- E1 =:= E2, B1 > B2.
allen_holds(finished_by, I1, I2) :- allen_holds(finishes, I2, I1).
allen_holds(equals, B1-E1, B2-E2) :- B1 =:= B2, E1 =:= E2.

allen_interval([B0, E0], _, B-E) :-
    !,
    time_value(B0, B),
    time_value(E0, E).
allen_interval(Event, C, B-E) :-
    atom(Event),
    event_bounds(Event, C, B, E),
    number(B),
    number(E).

/*  TraceKB: valid-time scopes (KnowRob's during, since and until).
*/
:- module(kb_scope,
          [ time_value/2,             % +Term, -Seconds
            in_scope/3,               % +Since, +Until, +Scope
            event_bounds/4            % +Event, +Ctx, -Begin, -End
          ]).
:- use_module(library(error)).
:- use_module(kb_syntax).
:- use_module(kb_terms, [literal_value/2]).
:- use_module(kb_store, [stored/8]).
:- use_module(kb_model, [iri/2]).
:- use_module(kb_expand).
:- use_module(kb_ctx, [ctx_view/2, ctx_now/2, with_scope/3]).
:- use_module(kb_eval, [eval/3]).

goal_expansion(G0, G) :- kb_goal_expansion(G0, G).

/** <module> Valid-time scopes

The scope operators of QUERY_LANGUAGE.md section 3 as a term file: `G
during [S,U]` (G's facts cover the whole interval; with S and U unbound
it binds them to the interval of each true result), `G during Event` (the
interval of an event), `G since T` (from T or before until now) and `G
until T` (at T).  Each evaluates G in a context whose scope is the one
the operator names (kb_ctx.pl: `cover(A, B)` or `any`).

The scope of a context is tested against a stored fact's valid time by
in_scope/3, and time points are read by time_value/2; kb_project.pl and
kb_neem.pl read time points the same way.  An event's interval,
event_bounds/4, is here rather than with occurs/1 (kb_term_temporal.pl)
because `G during Event` needs it, and the temporal terms need this
module's time points: this way neither needs the other.
*/

:- multifile
    kb_eval:term_goal/2,
    kb_eval:term_eval/3.

kb_eval:term_goal(G during _, [G]).
kb_eval:term_goal(G since _, [G]).
kb_eval:term_goal(G until _, [G]).

kb_eval:term_eval(G during Interval, C, R) :-
    eval_during(G, Interval, C, R).
kb_eval:term_eval(G since T, C, R) :-
    eval_since(G, T, C, R).
kb_eval:term_eval(G until T, C, R) :-
    eval_until(G, T, C, R).

eval_since(G, T, C, R) :-
    time_value(T, Since),
    ctx_now(C, Now),
    with_scope(C, cover(Since, Now), C1),
    eval(G, C1, R).

eval_until(G, T, C, R) :-
    time_value(T, Until),
    with_scope(C, cover(Until, Until), C1),
    eval(G, C1, R).

eval_during(G, Interval, C, R) :-
    interval_bounds(Interval, C, Since, Until),
    (   number(Since), number(Until)
    ->  with_scope(C, cover(Since, Until), C1),
        eval(G, C1, R)
    ;   with_scope(C, any, C1),
        eval(G, C1, R),
        bind_interval(R, Since, Until)
    ).

interval_bounds([S0, U0], _, S, U) :-
    !,
    optional_time(S0, S),
    optional_time(U0, U).
interval_bounds(Event, C, S, U) :-
    atom(Event),
    !,
    (   event_bounds(Event, C, S0, U0)
    ->  S = S0,
        (   var(U0) -> U = 1.0Inf ; U = U0 )
    ;   existence_error(event_interval, Event)
    ).
interval_bounds(Other, _, _, _) :-
    type_error(interval, Other).

optional_time(T, T) :-
    var(T),
    !.
optional_time(T0, T) :-
    time_value(T0, T).

bind_interval(r(true, S0-U0, _), S, U) :-
    !,
    bind_bound(S, S0, >=),
    bind_bound(U, U0, =<).
bind_interval(_, _, _).

bind_bound(V, Fact, _) :-
    var(V),
    !,
    V = Fact.
bind_bound(Given, Fact, >=) :- Given >= Fact.
bind_bound(Given, Fact, =<) :- Given =< Fact.

%! time_value(+Term, -Seconds) is det.
%
%  A time point: a number of Unix seconds or `inf`.

time_value(T, _) :-
    var(T),
    !,
    instantiation_error(T).
time_value(inf, 1.0Inf) :- !.
time_value(T, S) :-
    number(T),
    !,
    S is float(T).
time_value(T, S) :-
    literal_value(T, V),
    !,
    S is float(V).
time_value(T, _) :-
    type_error(time, T).

%! in_scope(+Since, +Until, +Scope) is semidet.
%
%  A fact valid over [Since, Until] is in Scope: it covers [A, B] for
%  `cover(A, B)`; any fact is in scope `any`.

in_scope(Since, Until, cover(A, B)) :-
    !,
    Since =< A,
    Until >= B.
in_scope(_, _, any).

%! event_bounds(+Event, +Ctx, -Begin, -End) is semidet.
%
%  An event's interval is dul:hasTimeInterval with
%  soma:hasIntervalBegin/End, as in KnowRob.  A missing end means the
%  event is still going on.

event_bounds(E, C, Begin, End) :-
    ctx_view(C, View),
    iri(dul:hasTimeInterval, HasI),
    iri(soma:hasIntervalBegin, HasB),
    iri(soma:hasIntervalEnd, HasE),
    stored(pos, E, HasI, I, _, _, _, View),
    (   stored(pos, I, HasB, B0, _, _, _, View)
    ->  time_value(B0, Begin)
    ;   true
    ),
    (   stored(pos, I, HasE, E0, _, _, _, View)
    ->  time_value(E0, End)
    ;   true
    ),
    !.


/*  Tests of kb_scope.pl: during, since, until and time points.
*/
:- use_module(library(plunit)).
:- use_module(kb_api).

:- begin_tests(kb_scope).

:- include('kb_testing.plt').

%  The gripper was closed from 100 to 200, and open since 200.

gripper :-
    fresh,
    tell("triple(g1, tracebot:state, closed) during [100, 200]"),
    tell("triple(g1, tracebot:state, open) since 200").

test(during_inside_the_interval_is_true) :-
    gripper,
    ask("triple(g1, tracebot:state, closed) during [120, 180]", true).
test(during_beyond_the_interval_is_not_true) :-
    gripper,
    ask("triple(g1, tracebot:state, closed) during [150, 250]", unknown).
test(during_with_unbound_bounds_binds_the_interval) :-
    gripper,
    ask("triple(g1, tracebot:state, closed) during [S, U]", true, [Solution]),
    assertion(memberchk('S'=100.0, Solution)),
    assertion(memberchk('U'=200.0, Solution)).
test(until_asks_one_time_point) :-
    gripper,
    ask("triple(g1, tracebot:state, closed) until 150", true),
    ask("triple(g1, tracebot:state, closed) until 250", unknown).
test(since_holds_until_now) :-
    gripper,
    ask("triple(g1, tracebot:state, open) since 300", true),
    ask("triple(g1, tracebot:state, closed) since 150", unknown).
test(a_fact_without_scope_is_not_now_if_it_ended) :-
    gripper,
    ask("triple(g1, tracebot:state, closed)", unknown),
    ask("triple(g1, tracebot:state, open)", true).
test(conjunction_intervals_must_meet) :-
    gripper,
    tell("triple(g1, tracebot:holds, c1) during [150, 300]"),
    ask("(triple(g1, tracebot:state, closed), triple(g1, tracebot:holds, c1)) during [S, U]",
        true, [Solution]),
    assertion(memberchk('S'=150.0, Solution)),
    assertion(memberchk('U'=200.0, Solution)).
test(typed_time_literals_are_time_points) :-
    gripper,
    ask("triple(g1, tracebot:state, closed) until '150'^^xsd:double", true).

%  An event names its interval.

test(during_an_event_uses_its_interval) :-
    gripper,
    tell("[triple(e1, dul:hasTimeInterval, i1), triple(i1, soma:hasIntervalBegin, 110), triple(i1, soma:hasIntervalEnd, 190)]"),
    ask("triple(g1, tracebot:state, closed) during e1", true),
    refusal("triple(g1, tracebot:state, closed) during e2", Type),
    assertion(Type == existence_error).

%  Errors: a time must be a number, a numeric literal or inf.

test(a_bad_time_is_a_type_error) :-
    gripper,
    refusal("triple(g1, tracebot:state, closed) until soon", Type),
    assertion(Type == type_error).
test(an_unbound_time_is_an_instantiation_error) :-
    gripper,
    refusal("triple(g1, tracebot:state, closed) until T", Type),
    assertion(Type == instantiation_error).

%  The module's own predicates.

test(time_value) :-
    kb_scope:time_value(5, A),
    assertion(A =:= 5.0), assertion(float(A)),
    kb_scope:time_value(inf, B),
    assertion(B =:= inf),
    catch(kb_scope:time_value(now, _), error(E, _), true),
    assertion(E = type_error(time, now)).
test(in_scope) :-
    assertion(kb_scope:in_scope(0.0, 10.0, cover(2.0, 3.0))),
    assertion(\+ kb_scope:in_scope(0.0, 10.0, cover(2.0, 11.0))),
    assertion(kb_scope:in_scope(20.0, 30.0, any)).

:- end_tests(kb_scope).

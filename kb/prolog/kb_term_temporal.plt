/*  Tests of kb_term_temporal.pl: occurs/1, event_interval/3, Allen relations.
*/
:- use_module(library(plunit)).
:- use_module(kb_api).

:- begin_tests(kb_term_temporal).

:- include('kb_testing.plt').

%  Grasp 10..20, lift 20..30, insert 15..25, release from 40 (still going).

events :-
    fresh,
    tell("occurs(grasp) during [10, 20]"),
    tell("occurs(lift) during [20, 30]"),
    tell("occurs(insert) during [15, 25]"),
    tell("event_interval(release, 40, _)").

test(event_interval_reads_the_bounds) :-
    events,
    ask("event_interval(grasp, B, E)", true, [Solution]),
    assertion(memberchk('B'=10.0, Solution)),
    assertion(memberchk('E'=20.0, Solution)).
test(occurs_overlaps_with_endpoints_included) :-
    events,
    ask("occurs(grasp) during [20, 25]", true),
    ask("occurs(grasp) during [21, 25]", false),
    ask("occurs(release) during [1000, 2000]", true).
test(occurs_of_an_unknown_event_is_unknown) :-
    events,
    ask("occurs(nothing)", unknown).
test(occurs_enumerates_events) :-
    events,
    values("occurs(E) during [26, 27]", 'E', Es),
    maplist(iri, [lift], Expected),
    assertion(Es == Expected).
test(allen_meets_is_not_before) :-
    events,
    ask("interval_meets(grasp, lift)", true),
    ask("interval_before(grasp, lift)", false),
    ask("interval_after(lift, grasp)", false).
test(allen_overlaps_and_during) :-
    events,
    ask("interval_overlaps(grasp, insert)", true),
    ask("interval_overlapped_by(insert, grasp)", true),
    ask("interval_during([16, 18], grasp)", true),
    ask("interval_contains(grasp, [16, 18])", true),
    ask("interval_equals(grasp, [10, 20])", true),
    ask("interval_starts([10, 15], grasp)", true),
    ask("interval_finishes([15, 20], grasp)", true).
test(allen_without_an_end_is_unknown) :-
    events,
    ask("interval_before(grasp, release)", unknown),
    ask("interval_before(grasp, [25, 26])", true).
test(event_interval_is_projected_on_an_interval_individual) :-
    events,
    ask("triple(grasp, dul:hasTimeInterval, I), triple(I, soma:hasIntervalBegin, 10.0)", true).

:- end_tests(kb_term_temporal).

/*  Tests of kb_archive.pl: which records archiving an episode moves out,
    when an episode is due, loading archived records back for the views
    as of a time, and the IRIs a query names.
*/
:- use_module(library(plunit)).
:- use_module(kb_api).
:- use_module(kb_syntax, [op(_, _, _)]).

:- begin_tests(kb_archive).

:- include('kb_testing.plt').

%  Two ended runs that share an action, an open run, a participant with
%  a type, and a note told and then untold (an ended belief).

runs :-
    fresh,
    tell("[is_episode(e1), has_subevent(e1, a1), has_subevent(e1, shared), event_interval(e1, 10.0, 20.0), has_participant(a1, c1), has_type(c1, tracebot:'Canister'), has_type(a1, dul:'Action'), triple(a1, tracebot:hasNote, \"n\")]"),
    untell("triple(a1, tracebot:hasNote, \"n\")"),
    tell("[is_episode(e2), has_subevent(e2, a2), has_subevent(e2, shared), event_interval(e2, 30.0, 40.0)]"),
    tell("[is_episode(e3), has_subevent(e3, a3), event_interval(e3, 50.0, _)]").

archive(E) :-
    iri(E, IRI),
    next_tx(Tx),
    kb_store:apply_changes(Tx, [archive(IRI)]).

test(only_ended_runs_are_due_by_their_end) :-
    runs,
    iri(e1, E1), iri(e2, E2),
    kb_archive:archive_due(19.0, []),
    kb_archive:archive_due(20.0, [E1]),
    kb_archive:archive_due(1.0e12, [E1, E2]).
test(a_node_another_episode_owns_stays) :-
    runs,
    iri(a1, A1), iri(shared, Shared), iri(e1, E1),
    kb_archive:archived_subjects(E1, Subjects),
    memberchk(A1, Subjects),
    memberchk(E1, Subjects),
    \+ memberchk(Shared, Subjects).
test(archiving_moves_current_and_ended_records_out_and_keeps_participants) :-
    runs,
    archive(e1),
    ask("has_type(a1, dul:'Action')", Gone),
    Gone \== true,
    ask("has_type(c1, tracebot:'Canister')", true),
    ask("has_subevent(e2, shared)", true),
    iri(a1, A1),
    \+ kb_store:stored(pos, A1, _, _, _, _, _, ever),
    iri(e1, E1),
    kb_store:archived_episode(E1, _),
    kb_archive:archive_due(1.0e12, Due),
    \+ memberchk(E1, Due).
test(archived_rows_loaded_back_are_seen_as_of_a_time_not_now) :-
    runs,
    iri(e1, E1), iri(a1, A1), iri(tracebot:hasNote, Note),
    kb_archive:archive_rows(E1, Rows, Summary),
    Summary.iri == E1,
    memberchk([A1, Note, _, false, pos, _, _, _, Ended], Rows),
    integer(Ended),
    archive(e1),
    findall(r(S, P, O, K, Si, Un, T, En),
            ( member([S, P, O0, IsIRI, K, Si0, Un0, T, En0], Rows),
              ( IsIRI == true -> O = O0 ; term_string(O, O0) ),
              ( Si0 == "inf" -> Si = inf ; Si = Si0 ),
              ( Un0 == "inf" -> Un = inf ; Un = Un0 ),
              ( En0 == null -> En = none ; En = En0 ) ),
            Records),
    kb_store:load_archived(E1, Records),
    ask_at("has_type(a1, dul:'Action')", latest, Hidden),
    Hidden \== true,
    kb_store:show_archived([E1]),
    ask("has_type(a1, dul:'Action')", Now),
    Now \== true,
    ask_at("has_type(a1, dul:'Action')", latest, true),
    ask_at("triple(a1, tracebot:hasNote, \"n\")", latest, Untold),
    Untold \== true,
    ask_at("triple(a1, tracebot:hasNote, \"n\")", 1001.5, true),
    kb_store:unload_archived(E1),
    ask_at("has_type(a1, dul:'Action')", latest, Unloaded),
    Unloaded \== true.
test(a_query_names_its_iris_expanded) :-
    iri(tracebot:x, X), iri(soma:'Grasping', G),
    kb_syntax:read_query("triple(tracebot:x, rdf:type, soma:'Grasping')", Q0, _),
    kb_terms:expand_term_iris(Q0, Q),
    kb_archive:query_iris(Q, IRIs),
    memberchk(X, IRIs),
    memberchk(G, IRIs).

:- end_tests(kb_archive).

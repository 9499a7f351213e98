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
    records(Rows, Records),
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

test(archived_records_come_where_the_store_in_memory_has_them) :-
    % A subject with archived records and records told later, and a
    % pattern of any subject: loaded back, the archived ones are
    % enumerated among the others in the order they were told.  (Within
    % one transaction, archived records come before those in memory.)
    iri(e1, E1), iri(a1, A1), iri(dul:hasConstituent, Type),
    runs,
    later,
    findall(P-O, kb_store:stored(pos, A1, P, O, _, _, _, at(inf)), Expected),
    findall(S-O, kb_store:stored(pos, S, Type, O, _, _, _, at(inf)), ExpectedAll),
    runs,
    kb_archive:archive_rows(E1, Rows, _),
    archive(e1),
    later,
    records(Rows, Records),
    kb_store:load_archived(E1, Records),
    kb_store:show_archived([E1]),
    findall(P-O, kb_store:stored(pos, A1, P, O, _, _, _, at(inf)), Got),
    findall(S-O, kb_store:stored(pos, S, Type, O, _, _, _, at(inf)), GotAll),
    kb_store:show_archived([]),
    assertion(Got == Expected),
    assertion(GotAll == ExpectedAll),
    length(GotAll, 6).
test(a_node_told_about_after_its_archive_is_noted_as_returned) :-
    iri(e1, E1), iri(a1, A1), iri(a9, A9), iri(shared, Shared),
    runs,
    archive(e1),
    kb_store:returned_episodes([E1-1]),  % its node `shared` stays in memory, owned by e2 too
    kb_store:arrived_subjects([]),
    later,
    kb_store:arrived_subjects(Arrived),
    assertion(msort(Arrived, [A1, A9])),
    kb_store:note_returned([A1-E1], Arrived),
    kb_store:arrived_subjects([]),
    tell("triple(a1, tracebot:hasNote, \"again\")"),
    archive(e2),  % drops `shared`: e1's entry is still computed, for a1
    assertion(\+ kb_store:returned_(Shared, _)),
    kb_store:returned_episodes(Episodes),
    assertion(Episodes == [E1-4]).  % `shared`; a1 noted, told about; `shared` gone

%  Told after the archive of e1: a note on its action a1, a new action
%  a9 of e2 with a type (a subject no archived episode has).

later :-
    tell("[triple(a1, tracebot:hasNote, \"later\"), has_type(a9, dul:'Action'), has_subevent(e2, a9)]").

records(Rows, Records) :-
    findall(r(S, P, O, K, Si, Un, T, En),
            ( member([S, P, O0, IsIRI, K, Si0, Un0, T, En0], Rows),
              ( IsIRI == true -> O = O0 ; term_string(O, O0) ),
              ( Si0 == "inf" -> Si = inf ; Si = Si0 ),
              ( Un0 == "inf" -> Un = inf ; Un = Un0 ),
              ( En0 == null -> En = none ; En = En0 ) ),
            Records).

:- end_tests(kb_archive).

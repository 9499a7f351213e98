/*  TraceKB: archiving closed episodes out of memory.
*/
:- module(kb_archive,
          [ archive_due/2,            % +Cutoff, -Episodes
            archive_rows/3,           % +Episode, -Rows, -Summary
            archived_summary/3,       % +Episode, -Summary, -Count
            archived_subjects/2,      % +Episode, -Subjects
            query_iris/2              % +Goal, -IRIs
          ]).
:- use_module(library(lists)).
:- use_module(library(apply)).
:- use_module(library(ordsets)).
:- use_module(library(pairs)).
:- use_module(library(occurs)).
:- use_module(kb_model, [iri/2]).
:- use_module(kb_terms).
:- use_module(kb_store).
:- use_module(kb_neem, [episode/2, owned_nodes/3, episode_summary/3, episode_end/3]).

/** <module> Archiving closed episodes

An episode whose interval has ended, and whose retention window has
passed, is *archived*: the records of its owned nodes (kb_neem.pl: the
episode, its actions, their tasks, intervals, parameters, roles, the
run's world state and its fluents), current and ended, leave Prolog
memory for the store's facts table.  A node that another episode in
memory owns too stays, and so does `tracebot:CurrentState`, the state
shared by actions of no run; so do participants (equipment, objects),
classes and everything else not owned by the episode.

Archiving is the journaled change `archive(Episode)` (kb_store's
apply_changes/2 calls archive_hook/2, defined here), so a replay drops
the same records: which records go is a function of the store at that
point of the journal, which a replay reproduces exactly.  The rows
archive_rows/3 gives are what the facts table holds (their digest is in
the archive entry); kb/engine/archive.py writes them before the entry.
*/

:- multifile kb_store:archive_hook/2.

kb_store:archive_hook(_, Episode) :-
    owned_nodes(Episode, ever, Nodes),
    archived_subjects(Episode, Subjects),
    maplist(drop_subject, Subjects),
    ord_subtract(Nodes, Subjects, Staying),  % shared: the list of episodes computes its entry
    findall(S-Episode, member(S, Staying), Pairs),
    note_returned(Pairs, []).

%! archive_due(+Cutoff, -Episodes:list) is det.
%
%  The episodes in memory whose interval ended at or before Cutoff (Unix
%  seconds), oldest end first.  An open episode is never due.

archive_due(Cutoff, Episodes) :-
    findall(End-E,
            ( episode(E, now),
              \+ archived_episode(E, _),
              episode_end(E, now, End),
              number(End),
              End =< Cutoff ),
            Pairs0),
    sort(Pairs0, Pairs),
    pairs_values(Pairs, Episodes0),
    list_to_set(Episodes0, Episodes).

%! archived_subjects(+Episode, -Subjects:list) is det.
%
%  The subjects whose records archiving Episode moves out: its owned nodes
%  over every record ever believed, less those another episode in memory
%  owns and the shared current state.

archived_subjects(E, Subjects) :-
    owned_nodes(E, ever, Nodes),
    findall(N, ( episode(E2, ever), E2 \== E,
                 owned_nodes(E2, ever, N2), member(N, N2) ), Shared0),
    iri(tracebot:'CurrentState', Current),
    sort([Current|Shared0], Shared),
    ord_subtract(Nodes, Shared, Subjects).

%! archive_rows(+Episode, -Rows:list, -Summary:dict) is semidet.
%
%  The facts-table rows of archiving Episode, each
%  [S, P, O, IRI, Kind, Since, Until, Told, Ended]: O the object's IRI
%  (IRI true; `-` for a closure) or its term text (IRI false: a literal,
%  or an atom the bridge would turn into a value, such as `true`), Since and
%  Until Unix seconds (`"inf"` open), Told and Ended microseconds (Ended
%  null while believed).  Summary is its entry in the list of episodes
%  now.  The rows are in the order the store enumerates them (current
%  records as told, then ended ones as ended: records_of/2), so that
%  loaded back they are enumerated among the others as before.  Fails
%  when Episode is not an episode in memory.

archive_rows(E, Rows, Summary) :-
    episode(E, now),
    !,
    episode_summary(now, E, Summary),
    archived_subjects(E, Subjects),
    records_of(Subjects, Records),
    maplist(row, Records, Rows).

row(r(S, P, O, Kind, Since, Until, Told, Ended0),
    [S, P, OText, IRI, Kind, SinceJ, UntilJ, Told, Ended]) :-
    (   atom(O), \+ bridge_word(O)
    ->  OText = O, IRI = true
    ;   format(string(OText), "~k", [O]), IRI = false
    ),
    time_json(Since, SinceJ),
    time_json(Until, UntilJ),
    ( Ended0 == none -> Ended = null ; Ended = Ended0 ).

%  Atoms the bridge turns into Python values, so they cross as text.

bridge_word(true).
bridge_word(false).
bridge_word(null).

time_json(T, "inf") :- number(T), T =:= inf, !.
time_json(T, T).

%! archived_summary(+Episode, -Summary:dict, -Count:integer) is semidet.
%
%  The entry in the list of episodes of the archived Episode now, its
%  rows loaded and shown (view `latest`), as its NEEM read has it.  Its
%  owned nodes with records in memory (told about since its archive,
%  new actions added to it) are noted as returned, so that a change to
%  any of them counts: the summary holds while Count, the count of
%  changes returned_episodes/1 gives, stays.  Fails when Episode is no
%  episode.

archived_summary(E, Summary, Count) :-
    view(latest, View),
    episode(E, View),
    !,
    episode_summary(View, E, Summary),
    owned_nodes(E, View, Nodes),
    include(in_memory, Nodes, Here),
    findall(S-E, member(S, Here), Pairs),
    note_returned(Pairs, []),
    returned_episodes(Counts),
    ( memberchk(E-Count, Counts) -> true ; Count = 0 ).

%! query_iris(+Goal, -IRIs:list) is det.
%
%  The IRIs (atoms with a colon) an expanded query names, sorted: the
%  archived episodes they lead to are loaded before an ask as of a time.

query_iris(Goal, IRIs) :-
    term_atoms(Goal, Atoms),
    include(has_colon, Atoms, IRIs0),
    sort(IRIs0, IRIs).

has_colon(A) :-
    sub_atom(A, _, _, _, ':'),
    !.

term_atoms(T, Atoms) :-
    findall(A, ( sub_term(A, T), atom(A) ), Atoms).

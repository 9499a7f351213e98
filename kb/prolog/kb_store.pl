/*  TraceKB: the bitemporal fact store.
*/
:- module(kb_store,
          [ stored/8,                 % +Kind, ?S, ?P, ?O, -Since, -Until, -Told, +View
            has_negative/2,           % +S, +View
            has_negative_property/2,  % +P, +View
            current_record/7,         % +Kind, ?S, ?P, ?O, ?Since, ?Until, ?Told
            view/2,                   % +AsOf, -View
            apply_changes/2,          % +TxTime, +Changes
            undo_changes/2,           % +TxTime, +Changes
            save_snapshot/2,          % +File, +Position
            load_snapshot/2,          % +File, -Position
            clear_store/0,
            terminology_generation/1, % -Generation
            ontology_loaded/1,        % ?Digest
            swrl_rule/3,              % ?Label, ?Head, ?Body
            rule_for/5,               % ?P, -Label, ?S, ?O, -Body
            rule_for/6,               % ?P, -Label, ?S, ?O, -Body, -Id
            class_definition/2,       % ?Class, ?Expression
            defined_head/2,           % ?IRI, ?Arity
            store_statistics/1,       % -Dict
            records_of/2,             % +Subjects, -Records
            drop_subject/1,           % +S
            archived_episode/2,       % ?Episode, ?Told
            load_archived/2,          % +Episode, +Records
            unload_archived/1,        % ?Episode
            show_archived/1,          % +Episodes
            arrived_subjects/1,       % -Subjects
            note_returned/2,          % +Pairs, +Seen
            returned_episodes/1,      % -Pairs
            in_memory/1               % +S
          ]).
:- use_module(library(lists)).
:- use_module(library(apply)).
:- use_module(library(aggregate)).
:- use_module(library(error)).
:- use_module(kb_terms).

/** <module> Bitemporal fact store

Every record carries two intervals:

  - valid time `[Since, Until]`: when the fact held in the world (KnowRob
    scopes, QUERY_LANGUAGE.md section 3), stored as the atom `u` for the
    universal scope [0, inf] that most facts have, else as `Since-Until`;
  - transaction time: `Told` (integer microseconds) when the knowledge base
    started believing it and, once the belief has ended, `Ended`.

Current beliefs and ended ones are kept apart, so that a query about now
never looks at history:

  - fact(S, P, O, When): a current fact;
  - neg(S, P, O, When): a current negative fact (`kb_project(\+ G)`);
  - closure(S, P, When): a current local closure (these are all the
    P-values of S);
  - ended(S, P, O, Kind, Scope, Told, Ended): a belief that ended.

When is `Told` alone for the universal scope, else `s(Since, Until,
Told)`: one argument fewer for the common case saves 16 bytes a fact.

Records are never deleted: ending a belief moves the record to ended/7.
A view is `now` or `at(T)`, beliefs held at transaction time T (µs), or
`ever`, every record current or ended (the view an archive takes).

An archived episode (kb_archive.pl) has left these predicates: its
records are in the store's facts table, and only `archived_episode/2`
remembers it.  Records of archived episodes loaded back on demand are
`archived_(S, P, O, Kind, Scope, Told, Ended, Episode)`, Ended `none`
while the belief holds; only the views `at(T)` see them (`at(1.0Inf)`,
the view `latest`, is now with them), and only those of the episodes
shown (show_archived/1) for the request running: an answer never depends
on what happens to be loaded, and a snapshot never holds them.

Once an episode is archived, a subject that gets a record while it has
none in memory is noted (`arrived_/1`): it may be a node of an archived
episode told about again.  kb/engine/archive.py takes these
(arrived_subjects/1), looks them up in the facts table, and notes those of
archived episodes (note_returned/2; archiving notes the episode's nodes
that stay in memory the same way): such an episode's entry in the list
of episodes is computed from its rows and memory, not the one archived,
and computed again only once a change has touched one of those nodes
(`touched_/2` counts them).  Arrivals and returned nodes are in the
snapshot, and a replay notes the same arrivals again; the counts are the
process's own.
Subject first keeps first-argument indexing useful for subject lookups;
SWI-Prolog's JIT indexes cover the other argument patterns.
*/

:- dynamic
    fact/4,
    neg/4,
    closure/3,
    ended/7,
    ontology_loaded/1,               % SHA-256 of an ontology file told
    rule_/5,                         % P, Id, Label, Head, Body (SWRL, from ontology and rule files)
    definition_/2,                   % Class, equivalent class expression
    defined_/2,                      % IRI, Arity: a head a rule file declares defined
    archived_episode/2,              % Episode, Told: archived at Told (µs)
    archived_/8,                     % S, P, O, Kind, Scope, Told, Ended, Episode (loaded on demand)
    shown_/1,                        % Episode: its loaded records are seen by the request running
    arrived_/1,                      % S: had no record in memory when one was added (episodes archived)
    returned_/2,                     % S, Episode: S, a node of the archived Episode, has records in memory
    selected_/1,                     % S: a subject records_of/2 is collecting
    touched_/2.                      % Episode, N: changes to its returned nodes (this process only)

:- multifile archive_hook/2.

%! archived_episode(?Episode, ?Told) is nondet.
%
%  Episode was archived by the transaction at Told (µs) (dynamic).

%! archive_hook(+Tx, +Episode) is det.
%
%  Applies the journaled change archive(Episode) at Tx (µs): kb_archive
%  defines it (multifile, so this module does not depend on the episode
%  model).

%! ontology_loaded(?Digest) is nondet.
%
%  The ontology file with SHA-256 Digest has been told (dynamic).

%! stored(+Kind, ?S, ?P, ?O, -Since, -Until, -Told, +View) is nondet.
%
%  Enumerates the records of Kind believed in View.  The facts of now, what
%  most asks read, once per solution, are read straight from fact/4: two
%  calls a solution fewer than through current/6 and scope_bounds/3.

stored(pos, S, P, O, Since, Until, Told, now) :-
    !,
    fact(S, P, O, When),
    when_bounds(When, Since, Until, Told).
stored(Kind, S, P, O, Since, Until, Told, now) :-
    !,
    current(Kind, S, P, O, Scope, Told),
    scope_bounds(Scope, Since, Until).
stored(Kind, S, P, O, Since, Until, Told, at(T)) :-
    !,
    (   shown_(_),
        \+ \+ ( shown_(E), archived_(S, P, O, Kind, _, _, _, E) )
    ->  with_archived(Kind, S, P, O, Scope, Told, T)
    ;   in_memory_at(Kind, S, P, O, Scope, Told, T)
    ),
    scope_bounds(Scope, Since, Until).
stored(Kind, S, P, O, Since, Until, Told, ever) :-
    (   current(Kind, S, P, O, Scope, Told)
    ;   ended(S, P, O, Kind, Scope, Told, _)
    ),
    scope_bounds(Scope, Since, Until).

%  The records in memory believed at T: the current ones in the order
%  told, then the ended ones in the order ended (as the clauses of fact/4
%  and ended/7 are asserted).

in_memory_at(Kind, S, P, O, Scope, Told, T) :-
    (   current(Kind, S, P, O, Scope, Told),
        Told =< T
    ;   ended(S, P, O, Kind, Scope, Told, Ended),
        Told =< T,
        T < Ended
    ).

%  The records believed at T with the shown archived ones that match,
%  each where the all-in-memory store would enumerate it.  Most patterns
%  that match archived records (the nodes of the episode read) match none
%  in memory: the archived ones alone, in the order they were loaded,
%  which is the store's when one episode is shown.  Otherwise the
%  archived ones (few: those of the episodes a request names) are sorted
%  by Told (current) or Ended (ended) and given among the ones in memory,
%  which are enumerated lazily; within one transaction, archived first.

with_archived(Kind, S, P, O, Scope, Told, T) :-
    \+ ( shown_(E1), shown_(E2), E1 \== E2 ),
    \+ current(Kind, S, P, O, _, _),
    \+ ended(S, P, O, Kind, _, _, _),
    !,
    shown_(E),
    archived_(S, P, O, Kind, Scope, Told, Ended, E),
    Told =< T,
    ( Ended == none -> true ; T < Ended ).
with_archived(Kind, S, P, O, Scope, Told, T) :-
    R = r(S, P, O, Scope, Told),
    findall(Told-R, ( shown_(E), archived_(S, P, O, Kind, Scope, Told, none, E), Told =< T ), Current0),
    keysort(Current0, Current),
    findall(Ended-R, ( shown_(E), archived_(S, P, O, Kind, Scope, Told, Ended, E),
                       Ended \== none, Told =< T, T < Ended ),
            Ended0),
    keysort(Ended0, Ended),
    (   interleaved(Current, Told-R, ( current(Kind, S, P, O, Scope, Told), Told =< T ), R)
    ;   interleaved(Ended, K-R, ( ended(S, P, O, Kind, Scope, Told, K), Told =< T, T < K ), R)
    ).

%  interleaved(+Pending, +Key-Template, :Goal, -Item): the Templates of
%  Goal's solutions, in order, with the Key-Item pairs of Pending (sorted
%  by key) each before the first solution of a larger key.  Goal runs on
%  a copy, so that an Item can bind what a solution would have.  Item is
%  Template (the caller's term).

interleaved([], _-Item, Goal, Item) :-
    !,
    call(Goal).                      % none archived: memory alone, as without any shown
interleaved(Pending, KeyTemplate, Goal, Item) :-
    copy_term(KeyTemplate-Goal, Key-Template-Copy),
    State = pending(Pending),
    (   call(Copy),
        arg(1, State, Left0),
        pending_before(Left0, Key, Before, Left),
        nb_setarg(1, State, Left),
        (   member(_-Item, Before)
        ;   Item = Template
        )
    ;   arg(1, State, Left),
        member(_-Item, Left)
    ).

pending_before([K-I|Ps], Key, [K-I|Before], Left) :-
    K @=< Key,
    !,
    pending_before(Ps, Key, Before, Left).
pending_before(Ps, _, [], Ps).

%! has_negative(+S, +View) is semidet.
%
%  S is the subject of some negative fact in View.  Most individuals have
%  none, and this first-argument lookup spares a refutation the walk over
%  every super-property and super-class of the atom to refute.

has_negative(S, now) :-
    !,
    neg(S, _, _, _),
    !.
has_negative(S, _) :-
    (   neg(S, _, _, _)
    ;   ended(S, _, _, neg, _, _, _)
    ;   shown_(E), archived_(S, _, _, neg, _, _, _, E)
    ),
    !.

%! has_negative_property(+P, +View) is semidet.
%
%  Some negative fact in View has property P (a JIT index on the second
%  argument): the same shortcut when the subject is unbound.

has_negative_property(P, now) :-
    !,
    neg(_, P, _, _),
    !.
has_negative_property(P, _) :-
    (   neg(_, P, _, _)
    ;   ended(_, P, _, neg, _, _, _)
    ;   shown_(E), archived_(_, P, _, neg, _, _, _, E)
    ),
    !.

current(pos, S, P, O, Scope, Told) :-
    fact(S, P, O, When),
    when_parts(When, Scope, Told).
current(neg, S, P, O, Scope, Told) :-
    neg(S, P, O, When),
    when_parts(When, Scope, Told).
current(closed, S, P, -, Scope, Told) :-
    closure(S, P, When),
    when_parts(When, Scope, Told).

when_parts(Told, u, Told) :-
    integer(Told),
    !.
when_parts(s(Since, Until, Told), Since-Until, Told).

current_clause(Kind, S, P, O, Scope, Told, Clause) :-
    when_parts(When, Scope, Told),
    !,
    kind_clause(Kind, S, P, O, When, Clause).

kind_clause(pos, S, P, O, When, fact(S, P, O, When)).
kind_clause(neg, S, P, O, When, neg(S, P, O, When)).
kind_clause(closed, S, P, -, When, closure(S, P, When)).

%  when_bounds(+When, -Since, -Until, -Told): when_parts/3 and
%  scope_bounds/3 in one.

when_bounds(Told, 0.0, 1.0Inf, Told) :-
    integer(Told),
    !.
when_bounds(s(Since, Until, Told), Since, Until, Told).

scope_bounds(u, 0.0, 1.0Inf) :- !.
scope_bounds(Since-Until, Since, Until).

scope(Since, Until, Scope) :-
    (   Since =:= 0, Until =:= inf
    ->  Scope = u
    ;   Scope = Since-Until
    ).

%! swrl_rule(?Label, ?Head, ?Body) is nondet.
%
%  The SWRL rules of the loaded ontologies (kb/swrl.py writes them).
%  Stored and journaled; their evaluation is the reasoning layer's.

swrl_rule(Label, Head, Body) :-
    rule_(_, _, Label, Head, Body).

%! rule_for(?P, -Label, ?S, ?O, -Body) is nondet.
%
%  A fresh copy of a rule whose head is triple(S, P, O); first-argument
%  indexing on P makes properties without rules cost one failed lookup.

rule_for(P, Label, S, O, Body) :-
    rule_(P, _, Label, triple(S, P, O), Body).

%! rule_for(?P, -Label, ?S, ?O, -Body, -Id) is nondet.
%
%  As rule_for/5, with the rule's Id: the hash of its head and body, the
%  same for identical rules.

rule_for(P, Label, S, O, Body, Id) :-
    rule_(P, Id, Label, triple(S, P, O), Body).

%! class_definition(?Class, ?Expression) is nondet.

class_definition(Class, Expression) :-
    definition_(Class, Expression).

%! defined_head(?IRI, ?Arity) is nondet.
%
%  A rule file declared the class (Arity 1) or property (Arity 2) IRI
%  `defined(Name/Arity)`: its rules are its completion.

defined_head(IRI, Arity) :-
    defined_(IRI, Arity).

%! view(+AsOf, -View) is det.
%
%  The view for an as-of time in Unix seconds, `none` for now, or
%  `latest` for now with the loaded archived episodes.

view(none, now) :- !.
view(latest, at(1.0Inf)) :- !.
view(Seconds, at(T)) :-
    micros(Seconds, T).

%! current_record(+Kind, ?S, ?P, ?O, ?Since, ?Until, ?Told) is nondet.
%
%  The records of Kind that are believed now.

current_record(Kind, S, P, O, Since, Until, Told) :-
    current(Kind, S, P, O, Scope, Told),
    scope_bounds(Scope, Since, Until).

%! apply_changes(+TxTime, +Changes) is det.
%
%  Applies the concrete changes of the transaction at TxTime (Unix
%  seconds, whole microseconds).  Changes are
%
%    - add(Kind, S, P, O, Since, Until): a new current record;
%    - end(Kind, S, P, O, Since, Until, Told): ends the belief in the
%      current record told at Told (µs);
%    - prefix(Prefix, Namespace);
%    - ontology(Digest): the file with this SHA-256 has been told;
%    - rule(Label, Head, Body), definition(Class, Expression): a SWRL rule
%      and an equivalent class expression of an ontology file;
%    - defined(IRI, Arity): a rule file's `defined(Name/Arity)`.
%
%  The same list replays the transaction from the journal, so nothing in
%  it depends on the clock or on random numbers.

apply_changes(Tx, Changes) :-
    micros(Tx, T),
    maplist(apply_change(T), Changes).

micros(Seconds, Micros) :-
    Micros is round(Seconds * 1000000).

apply_change(T, add(Kind, S, P, O, Si, Un)) :-
    scope(Si, Un, Scope),
    current_clause(Kind, S, P, O, Scope, T, Clause),
    note_terminology(P, O),
    note_arrival(S),
    note_touch(S),
    assertz(Clause).
apply_change(T, end(Kind, S, P, O, Si, Un, Told)) :-
    scope(Si, Un, Scope),
    current_clause(Kind, S, P, O, Scope, Told, Clause),
    note_terminology(P, O),
    note_touch(S),
    (   retract(Clause)
    ->  assertz(ended(S, P, O, Kind, Scope, Told, T))
    ;   existence_error(record, Clause)
    ).
apply_change(_, prefix(Prefix, NS)) :-
    add_prefix(Prefix, NS).
apply_change(_, ontology(Digest)) :-
    assertz(ontology_loaded(Digest)).
apply_change(_, rule(Label, Head, Body)) :-
    Head = triple(_, P, _),
    flag(kb_terminology, G, G + 1),
    variant_sha1(Head-Body, Id),
    assertz(rule_(P, Id, Label, Head, Body)).
apply_change(_, definition(Class, Expression)) :-
    assertz(definition_(Class, Expression)).
apply_change(_, defined(IRI, Arity)) :-
    (   defined_(IRI, Arity) -> true ; assertz(defined_(IRI, Arity)) ).
apply_change(T, archive(Episode)) :-
    archive_hook(T, Episode),
    unload_archived(Episode),
    assertz(archived_episode(Episode, T)).

%  A subject without a record in memory once an episode is archived: it
%  may be an archived node again (first-argument lookups; nothing without
%  an archive).

note_arrival(S) :-
    (   archived_episode(_, _),
        \+ fact(S, _, _, _),
        \+ arrived_(S),
        \+ in_memory(S)
    ->  assertz(arrived_(S))
    ;   true
    ).

%! arrived_subjects(-Subjects:list) is det.
%
%  The subjects noted as arrived and not yet looked up (see the module
%  header).

arrived_subjects(Subjects) :-
    findall(S, arrived_(S), Subjects).

%! note_returned(+Pairs:list, +Seen:list) is det.
%
%  Each S-Episode of Pairs: S, a node of the archived Episode, has
%  records in memory.  The arrived subjects Seen have been looked up.

note_returned(Pairs, Seen) :-
    forall(member(S-E, Pairs),
           (   returned_(S, E) -> true ; assertz(returned_(S, E)), touch(E) )),
    forall(member(S, Seen), retractall(arrived_(S))).

%! in_memory(+S) is semidet.
%
%  S has a record in memory, current or ended.

in_memory(S) :-
    (   fact(S, _, _, _) ; neg(S, _, _, _) ; closure(S, _, _) ; ended(S, _, _, _, _, _, _) ),
    !.

%  A change to S: the archived episodes it is a returned node of have
%  another summary (a first-argument lookup).

note_touch(S) :-
    (   returned_(S, _)
    ->  forall(returned_(S, E), touch(E))
    ;   true
    ).

touch(E) :-
    (   retract(touched_(E, N0)) -> N is N0 + 1 ; N = 1 ),
    assertz(touched_(E, N)).

%! returned_episodes(-Pairs:list) is det.
%
%  Episode-N for each archived episode of which a node has records in
%  memory, sorted: N counts the changes to those nodes in this process
%  (a summary computed at N holds until N changes).

returned_episodes(Pairs) :-
    findall(E, returned_(_, E), Es),
    sort(Es, Episodes),
    findall(E-N, ( member(E, Episodes), ( touched_(E, N) -> true ; N = 0 ) ), Pairs).

%! undo_changes(+TxTime, +Changes) is det.
%
%  Reverts apply_changes/2 for a transaction whose journal commit failed.

undo_changes(Tx, Changes) :-
    micros(Tx, T),
    reverse(Changes, Reversed),
    maplist(undo_change(T), Reversed).

undo_change(T, add(Kind, S, P, O, Si, Un)) :-
    scope(Si, Un, Scope),
    current_clause(Kind, S, P, O, Scope, T, Clause),
    note_terminology(P, O),
    ignore(retract(Clause)).
undo_change(T, end(Kind, S, P, O, Si, Un, Told)) :-
    scope(Si, Un, Scope),
    current_clause(Kind, S, P, O, Scope, Told, Clause),
    note_terminology(P, O),
    (   retract(ended(S, P, O, Kind, Scope, Told, T))
    ->  assertz(Clause)
    ;   true
    ).
undo_change(_, prefix(_, _)).
undo_change(_, ontology(Digest)) :-
    retractall(ontology_loaded(Digest)).
undo_change(_, rule(Label, Head, Body)) :-
    flag(kb_terminology, G, G + 1),
    ignore(retract(rule_(_, _, Label, Head, Body))).
undo_change(_, definition(Class, Expression)) :-
    ignore(retract(definition_(Class, Expression))).
undo_change(_, defined(IRI, Arity)) :-
    ignore(retract(defined_(IRI, Arity))).
undo_change(_, archive(Episode)) :-
    %  An archive is applied only after its entry is durable (see
    %  kb/engine/archive.py), so there is nothing to revert.
    domain_error(revertible_change, archive(Episode)).

%! records_of(+Subjects:list, -Records:list) is det.
%
%  Every record with a subject in Subjects, as r(S, P, O, Kind, Since,
%  Until, Told, Ended), Ended `none` while believed and O `-` for a
%  closure, in the order the store enumerates them: current records as told,
%  then ended ones as ended, whatever their subject (one pass over the
%  store), so that loaded back they interleave with the rest as they did.

records_of(Subjects, Records) :-
    setup_call_cleanup(
        forall(member(S, Subjects), assertz(selected_(S))),
        ( findall(r(S, P, O, Kind, Since, Until, Told, none),
                  ( current(Kind, S, P, O, Scope, Told), selected_(S), scope_bounds(Scope, Since, Until) ),
                  Current),
          findall(r(S, P, O, Kind, Since, Until, Told, Ended),
                  ( ended(S, P, O, Kind, Scope, Told, Ended), selected_(S), scope_bounds(Scope, Since, Until) ),
                  Ended),
          append(Current, Ended, Records) ),
        retractall(selected_(_))).

%! drop_subject(+S) is det.
%
%  Removes every record with subject S, current and ended (archiving).

drop_subject(S) :-
    flag(kb_terminology, G, G + 1),
    retractall(fact(S, _, _, _)),
    retractall(neg(S, _, _, _)),
    retractall(closure(S, _, _)),
    retractall(ended(S, _, _, _, _, _, _)),
    retractall(arrived_(S)),
    forall(retract(returned_(S, E)), touch(E)).

%! load_archived(+Episode, +Records:list) is det.
%
%  Loads the records of an archived episode (as records_of/2 gives
%  them) for the views `at(T)`, replacing those loaded before.

load_archived(Episode, Records) :-
    unload_archived(Episode),
    forall(member(r(S, P, O, Kind, Since, Until, Told, Ended), Records),
           ( scope(Since, Until, Scope),
             assertz(archived_(S, P, O, Kind, Scope, Told, Ended, Episode)) )).

%! unload_archived(?Episode) is det.

unload_archived(Episode) :-
    retractall(archived_(_, _, _, _, _, _, _, Episode)),
    retractall(shown_(Episode)).

%! show_archived(+Episodes:list) is det.
%
%  The loaded archived episodes the next requests see (in the views
%  `at(T)`), none when Episodes is [].  Which episodes happen to be loaded
%  (a cache) must not change an answer: the caller shows those a request
%  names, for that request only, holding the bridge meanwhile.

show_archived(Episodes) :-
    retractall(shown_(_)),
    forall(member(E, Episodes), assertz(shown_(E))).

%! terminology_generation(-Generation) is det.
%
%  A number that changes whenever a current belief changes that the
%  reasoner compiles (sub-classes, sub-properties, the OWL property
%  axioms, sameAs, disjointness, restrictions) or a rule is added, so
%  what it computed for the view `now` can be cached.

terminology_generation(G) :-
    get_flag(kb_terminology, G).

note_terminology(P, O) :-
    (   terminology_triple(P, O)
    ->  flag(kb_terminology, G, G + 1)
    ;   true
    ).

terminology_triple(P, _) :-
    terminology_property(P),
    !.
terminology_triple('http://www.w3.org/1999/02/22-rdf-syntax-ns#type', O) :-
    terminology_class(O).

terminology_property('http://www.w3.org/2000/01/rdf-schema#subClassOf').
terminology_property('http://www.w3.org/2000/01/rdf-schema#subPropertyOf').
terminology_property('http://www.w3.org/2002/07/owl#inverseOf').
terminology_property('http://www.w3.org/2002/07/owl#propertyChainAxiom').
terminology_property('http://www.w3.org/2002/07/owl#sameAs').
terminology_property('http://www.w3.org/2002/07/owl#disjointWith').
terminology_property('http://www.w3.org/2002/07/owl#members').
terminology_property('http://www.w3.org/2002/07/owl#disjointUnionOf').
terminology_property('http://www.w3.org/2002/07/owl#onProperty').

terminology_class('http://www.w3.org/2002/07/owl#SymmetricProperty').
terminology_class('http://www.w3.org/2002/07/owl#TransitiveProperty').
terminology_class('http://www.w3.org/2002/07/owl#AllDisjointClasses').

%! clear_store is det.

clear_store :-
    flag(kb_terminology, G, G + 1),
    retractall(fact(_,_,_,_)),
    retractall(neg(_,_,_,_)),
    retractall(closure(_,_,_)),
    retractall(ended(_,_,_,_,_,_,_)),
    retractall(ontology_loaded(_)),
    retractall(rule_(_, _, _, _, _)),
    retractall(definition_(_, _)),
    retractall(defined_(_, _)),
    retractall(archived_episode(_, _)),
    retractall(archived_(_, _, _, _, _, _, _, _)),
    retractall(shown_(_)),
    retractall(arrived_(_)),
    retractall(returned_(_, _)),
    retractall(touched_(_, _)).

%! save_snapshot(+File, +Position) is det.
%
%  Writes every record (history included, archived episodes' records
%  not: they are in the facts table) and the journal Position to
%  File, atomically: a temporary file is renamed over File.

save_snapshot(File, Position) :-
    atom_concat(File, '.tmp', Tmp),
    setup_call_cleanup(
        open(Tmp, write, Out, [type(binary)]),
        write_snapshot(Out, Position),
        close(Out)),
    rename_file(Tmp, File).

write_snapshot(Out, Position) :-
    added_prefixes(Prefixes),
    fast_write(Out, snapshot(4, Position, Prefixes)),
    forall(chunk(fact(_,_,_,_), Chunk), fast_write(Out, Chunk)),
    forall(chunk(neg(_,_,_,_), Chunk), fast_write(Out, Chunk)),
    forall(chunk(closure(_,_,_), Chunk), fast_write(Out, Chunk)),
    forall(chunk(ended(_,_,_,_,_,_,_), Chunk), fast_write(Out, Chunk)),
    forall(chunk(ontology_loaded(_), Chunk), fast_write(Out, Chunk)),
    forall(chunk(rule_(_, _, _, _, _), Chunk), fast_write(Out, Chunk)),
    forall(chunk(definition_(_, _), Chunk), fast_write(Out, Chunk)),
    forall(chunk(defined_(_, _), Chunk), fast_write(Out, Chunk)),
    forall(chunk(archived_episode(_, _), Chunk), fast_write(Out, Chunk)),
    forall(chunk(arrived_(_), Chunk), fast_write(Out, Chunk)),
    forall(chunk(returned_(_, _), Chunk), fast_write(Out, Chunk)),
    fast_write(Out, end_of_snapshot).

chunk(Template, Chunk) :-
    findnsols(10000, Template, Template, Chunk),
    Chunk \== [].

%! load_snapshot(+File, -Position) is det.
%
%  Replaces the store by the snapshot in File.

load_snapshot(File, Position) :-
    clear_store,
    setup_call_cleanup(
        open(File, read, In, [type(binary)]),
        read_snapshot(In, Position),
        close(In)).

read_snapshot(In, Position) :-
    fast_read(In, snapshot(4, Position, Prefixes)),
    forall(member(prefix(P, NS), Prefixes), add_prefix(P, NS)),
    fast_read(In, Term),
    read_chunks(Term, In).

read_chunks(end_of_snapshot, _) :- !.
read_chunks(Chunk, In) :-
    maplist(assertz, Chunk),
    fast_read(In, Next),
    read_chunks(Next, In).

%! store_statistics(-Stats:dict) is det.

store_statistics(_{facts: F, current_facts: C, negative: N, closures: K, ended: E}) :-
    clause_count(fact(_,_,_,_), C),
    clause_count(neg(_,_,_,_), N),
    clause_count(closure(_,_,_), K),
    clause_count(ended(_,_,_,_,_,_,_), E),
    aggregate_all(count, ended(_,_,_,pos,_,_,_), EndedFacts),
    F is C + EndedFacts.

clause_count(Head, N) :-
    (   predicate_property(Head, number_of_clauses(N0))
    ->  N = N0
    ;   N = 0
    ).

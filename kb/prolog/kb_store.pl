/*  TraceKB: the bitemporal fact store.
*/
:- module(kb_store,
          [ stored/8,                 % +Kind, ?S, ?P, ?O, -Since, -Until, -TxFrom, +View
            current_record/7,         % +Kind, ?S, ?P, ?O, ?Since, ?Until, ?TxFrom
            apply_changes/2,          % +TxTime, +Changes
            undo_changes/2,           % +TxTime, +Changes
            save_snapshot/2,          % +File, +Position
            load_snapshot/2,          % +File, -Position
            clear_store/0,
            terminology_generation/1, % -Generation
            store_statistics/1        % -Dict
          ]).
:- use_module(library(lists)).
:- use_module(library(apply)).
:- use_module(kb_terms).

/** <module> Bitemporal fact store

Every record carries two intervals:

  - valid time `[Since, Until]`: when the fact held in the world (KnowRob
    scopes, QUERY_LANGUAGE.md section 3);
  - transaction time `[TxFrom, TxTo)`: when the knowledge base believed it
    (section 4).  `TxTo` is `1.0Inf` while the belief is current.

Records are never deleted: ending a belief replaces the record by a copy
whose `TxTo` is the ending transaction's time.  A view is `now` (current
beliefs) or a transaction time T (beliefs held at T).

There are three kinds of record: `pos` (a fact), `neg` (an explicit
negative fact, `kb_project(\+ G)`) and `closed` (a local closure: these
are all the P-values of S).  Subject first keeps first-argument indexing
useful for the common subject lookups; SWI-Prolog's JIT indexes cover the
other argument patterns.
*/

:- dynamic
    fact/7,                          % S, P, O, Since, Until, TxFrom, TxTo
    neg/7,                           % S, P, O, Since, Until, TxFrom, TxTo
    closure/6.                       % S, P, Since, Until, TxFrom, TxTo

%! stored(+Kind, ?S, ?P, ?O, -Since, -Until, -TxFrom, +View) is nondet.
%
%  Enumerates the records of Kind believed in View.

stored(Kind, S, P, O, Since, Until, TxFrom, now) :-
    !,
    record(Kind, S, P, O, Since, Until, TxFrom, 1.0Inf).
stored(Kind, S, P, O, Since, Until, TxFrom, T) :-
    record(Kind, S, P, O, Since, Until, TxFrom, TxTo),
    TxFrom =< T,
    T < TxTo.

record(pos, S, P, O, Si, Un, TF, TT) :-
    fact(S, P, O, Si, Un, TF, TT).
record(neg, S, P, O, Si, Un, TF, TT) :-
    neg(S, P, O, Si, Un, TF, TT).
record(closed, S, P, -, Si, Un, TF, TT) :-
    closure(S, P, Si, Un, TF, TT).

record_clause(pos, S, P, O, Si, Un, TF, TT, fact(S, P, O, Si, Un, TF, TT)).
record_clause(neg, S, P, O, Si, Un, TF, TT, neg(S, P, O, Si, Un, TF, TT)).
record_clause(closed, S, P, -, Si, Un, TF, TT, closure(S, P, Si, Un, TF, TT)).

%! current_record(+Kind, ?S, ?P, ?O, ?Since, ?Until, ?TxFrom) is nondet.
%
%  The records of Kind that are believed now.

current_record(Kind, S, P, O, Since, Until, TxFrom) :-
    record(Kind, S, P, O, Since, Until, TxFrom, 1.0Inf).

%! apply_changes(+TxTime, +Changes) is det.
%
%  Applies the concrete changes of one transaction.  Changes are
%
%    - add(Kind, S, P, O, Since, Until): a new current record;
%    - end(Kind, S, P, O, Since, Until, TxFrom): ends the belief in the
%      current record that was added at TxFrom;
%    - prefix(Prefix, Namespace).
%
%  The same list replays the transaction from the journal, so nothing in
%  it depends on the clock or on random numbers.

apply_changes(Tx, Changes) :-
    maplist(apply_change(Tx), Changes).

apply_change(Tx, add(Kind, S, P, O, Si, Un)) :-
    record_clause(Kind, S, P, O, Si, Un, Tx, 1.0Inf, Clause),
    note_terminology(P),
    assertz(Clause).
apply_change(Tx, end(Kind, S, P, O, Si, Un, TF)) :-
    note_terminology(P),
    record_clause(Kind, S, P, O, Si, Un, TF, 1.0Inf, Current),
    record_clause(Kind, S, P, O, Si, Un, TF, Tx, Ended),
    (   retract(Current)
    ->  assertz(Ended)
    ;   existence_error(record, Current)
    ).
apply_change(_, prefix(Prefix, NS)) :-
    add_prefix(Prefix, NS).

%! undo_changes(+TxTime, +Changes) is det.
%
%  Reverts apply_changes/2 for a transaction whose journal commit failed.

undo_changes(Tx, Changes) :-
    reverse(Changes, Reversed),
    maplist(undo_change(Tx), Reversed).

undo_change(Tx, add(Kind, S, P, O, Si, Un)) :-
    note_terminology(P),
    record_clause(Kind, S, P, O, Si, Un, Tx, 1.0Inf, Clause),
    ignore(retract(Clause)).
undo_change(Tx, end(Kind, S, P, O, Si, Un, TF)) :-
    note_terminology(P),
    record_clause(Kind, S, P, O, Si, Un, TF, Tx, Ended),
    record_clause(Kind, S, P, O, Si, Un, TF, 1.0Inf, Current),
    (   retract(Ended)
    ->  assertz(Current)
    ;   true
    ).
undo_change(_, prefix(_, _)).

%! terminology_generation(-Generation) is det.
%
%  A number that changes whenever a current sub-class or sub-property
%  belief changes, so closures computed for the view `now` can be cached.

terminology_generation(G) :-
    flag(kb_terminology, G, G).

note_terminology(P) :-
    (   terminology_property(P)
    ->  flag(kb_terminology, G, G + 1)
    ;   true
    ).

terminology_property('http://www.w3.org/2000/01/rdf-schema#subClassOf').
terminology_property('http://www.w3.org/2000/01/rdf-schema#subPropertyOf').

%! clear_store is det.

clear_store :-
    flag(kb_terminology, G, G + 1),
    retractall(fact(_,_,_,_,_,_,_)),
    retractall(neg(_,_,_,_,_,_,_)),
    retractall(closure(_,_,_,_,_,_)).

%! save_snapshot(+File, +Position) is det.
%
%  Writes every record (history included) and the journal Position to
%  File, atomically: a temporary file is renamed over File.

save_snapshot(File, Position) :-
    atom_concat(File, '.tmp', Tmp),
    setup_call_cleanup(
        open(Tmp, write, Out, [type(binary)]),
        write_snapshot(Out, Position),
        close(Out)),
    rename_file(Tmp, File).

write_snapshot(Out, Position) :-
    findall(prefix(P, NS), kb_terms:prefix_(P, NS), Prefixes),
    fast_write(Out, snapshot(1, Position, Prefixes)),
    forall(chunk(fact(_,_,_,_,_,_,_), Chunk), fast_write(Out, Chunk)),
    forall(chunk(neg(_,_,_,_,_,_,_), Chunk), fast_write(Out, Chunk)),
    forall(chunk(closure(_,_,_,_,_,_), Chunk), fast_write(Out, Chunk)),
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
    fast_read(In, snapshot(1, Position, Prefixes)),
    forall(member(prefix(P, NS), Prefixes), add_prefix(P, NS)),
    fast_read(In, Term),
    read_chunks(Term, In).

read_chunks(end_of_snapshot, _) :- !.
read_chunks(Chunk, In) :-
    maplist(assertz, Chunk),
    fast_read(In, Next),
    read_chunks(Next, In).

%! store_statistics(-Stats:dict) is det.

store_statistics(_{facts: F, current_facts: C, negative: N, closures: K}) :-
    predicate_property(fact(_,_,_,_,_,_,_), number_of_clauses(F)),
    aggregate_all(count, fact(_,_,_,_,_,_,1.0Inf), C),
    predicate_property(neg(_,_,_,_,_,_,_), number_of_clauses(N)),
    predicate_property(closure(_,_,_,_,_,_), number_of_clauses(K)).

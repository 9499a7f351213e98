/*  TraceKB: the request entry point the Python bridge calls.
*/
:- module(kb_api,
          [ tracekb_request/3         % +Request, +Payload, -Reply
          ]).
:- use_module(library(lists)).
:- use_module(library(apply)).
:- use_module(library(error)).
:- use_module(library(yall)).
:- use_module(library(solution_sequences)).
:- use_module(library(pairs)).
:- use_module(kb_limits).
:- use_module(kb_syntax).
:- use_module(kb_terms).
:- use_module(kb_store).
:- use_module(kb_model).
:- use_module(kb_ctx, [new_ctx/5, found/1, set_found/1]).
:- use_module(kb_eval, [eval/3]).
:- use_module(kb_whitelist, [check_goal/1]).
:- use_module(kb_memo, [memoised/1]).
:- use_module(kb_prepared).
:- use_module(kb_project).
:- use_module(kb_neem).
:- use_module(kb_archive).
%  The term files plug into kb_eval through its hooks: loaded, not imported.
:- use_module(kb_scope, []).
:- use_module(kb_term_triple, []).
:- use_module(kb_term_temporal, []).
:- use_module(kb_term_activity, []).
:- use_module(kb_term_terminology, []).
:- use_module(kb_term_verification, []).
:- use_module(kb_term_plan, []).
:- use_module(kb_term_world, []).
:- use_module(kb_validation, []).
:- use_module(kb_builtins, []).

/** <module> Requests across the Python bridge

Each request crosses the bridge once: tracekb_request/3 takes the request
as term text built by the Python side from trusted values, the payload
(query text, change lists) as a string, and returns one JSON-shaped term
that the bridge's C side (kb/_swipl.c) turns into Python values: dicts,
lists, strings, numbers, the atoms true, false and null, other atoms as
strings, and the solution forms rows(Rows) and bindings(Pairs) of
Name=Value lists (an IRI value is `{"@id": IRI}`, any other is encoded by
value_json/2).  An ask's answer is converted inside its time limit by
python_answer/2, a foreign predicate kb/_swipl.c defines in this module,
and the reply names it `converted(Index)`.  It never throws: errors come back as
`{"error": {"type", "message"}}` where type is the kind of the Prolog
error term (HTTP_API.md).

Requests: the grammar, one Python function per handle/3 clause, is in
kb/engine/protocol.py, which builds every request text.
*/

%! tracekb_request(+Request:string, +Payload:string, -Reply) is det.

tracekb_request(RequestText, Payload, Reply) :-
    replying(( request_term(RequestText, Request),
               handle(Request, Payload, Reply) ),
             Reply).

%  request_term(+Text, -Request): the request Text reads as.  Asks
%  repeat the same request text (it carries no time unless the ask is
%  as of one), so the last ground request read is kept, per engine.

request_term(Text, Request) :-
    nb_current(kb_request_text, Text0),
    Text0 == Text,
    !,
    nb_getval(kb_request_term, Request).
request_term(Text, Request) :-
    term_string(Request, Text),
    (   ground(Request)
    ->  nb_setval(kb_request_text, Text),
        nb_setval(kb_request_term, Request)
    ;   true
    ).

%  replying(:Goal, -Reply): Goal binds Reply; an error it throws becomes
%  the error reply, a failure a system_error.

replying(Goal, Reply) :-
    (   catch(Goal, E, error_reply(E, Reply))
    ->  true
    ;   Reply = _{error: _{type: system_error, message: "request failed"}}
    ).

%  each_answer(+Ask, +Query, -Reply): one ask of a batch, its error in its
%  place; each has its own time limit.  It runs inside findall/3, whose
%  backtracking frees what the ask left on the stacks before the next one
%  (the reply copied out is small: converted(Index) or an error): 7 % less
%  CPU per ask in a batch of 32 (issue 21).

each_answer(Ask, Query, Reply) :-
    findall(R, replying(handle(Ask, Query, R), R), [Reply]).

handle(ask(Limit, AsOf, Now0, Explain, TimeLimit), Text, converted(Index)) :-
    (   Now0 == now -> get_time(Now) ; Now = Now0 ),
    call_with_deadline(TimeLimit,
                       memoised(( compiled_query(Text, Compiled),
                                  ask_compiled(Compiled, Limit, AsOf, Now, Explain, Answer),
                                  python_answer(Answer, Index) ))).
handle(ask_bound(Limit, AsOf, Now0, Explain, TimeLimit, Text), Values, converted(Index)) :-
    (   Now0 == now -> get_time(Now) ; Now = Now0 ),
    call_with_deadline(TimeLimit,
                       memoised(( compiled_query(Text, Compiled0),
                                  bind_values(Compiled0, Values, Compiled),
                                  ask_compiled(Compiled, Limit, AsOf, Now, Explain, Answer),
                                  python_answer(Answer, Index) ))).
handle(prepare(TimeLimit), Text, _{variables: Names}) :-
    call_with_deadline(TimeLimit, prepared_query(Text, compiled(_, Bindings, _))),
    maplist(binding_name, Bindings, Names).
handle(ask_each(Asks), Texts, Reply) :-
    term_string(Queries, Texts),
    must_be(list(string), Queries),
    maplist(each_answer, Asks, Queries, Reply).
handle(tell(Op, Tx, TimeLimit), Text, Reply) :-
    read_query(Text, Query, Bindings),
    call_with_deadline(TimeLimit, tell(Op, Query, Bindings, Tx, Reply)).
handle(local_names, _, _{resources: Pairs, prefixes: Prefixes}) :-
    findall(R, known_resource(R), Rs0),
    sort(Rs0, Rs),
    findall([Local, R], ( member(R, Rs), local_name(R, Local) ), Pairs),
    findall([P, NS], kb_prefix(P, NS), Prefixes).
handle(ontology_loaded(Digest), _, _{loaded: Loaded}) :-
    (   ontology_loaded(Digest) -> Loaded = true ; Loaded = false ).
handle(load(Tx, Digest), Text, _{changes: ChangesText, count: N}) :-
    term_string(Items, Text, [module(kb_syntax)]),
    partition([I]>>(I = prefix(_, _)), Items, Prefixes0, Others),
    partition([I]>>(I = t(_, _, _)), Others, Triples, Terminology0),
    include(register_new_prefix, Prefixes0, Prefixes),
    new_ctx(now, Tx, cover(Tx, Tx), true, Ctx),
    load_triples(Triples, Tx, Ctx, Changes0),
    maplist(expand_term_iris, Terminology0, Terminology),
    apply_changes(Tx, [ontology(Digest)|Terminology]),
    append([Prefixes, Changes0, [ontology(Digest)|Terminology]], Changes),
    length(Changes, N),
    changes_text(Changes, ChangesText).
handle(replay, Text, _{replayed: N}) :-
    term_string(Txs, Text),
    foldl(replay_tx, Txs, 0, N).
handle(undo(Tx), Text, _{undone: true}) :-
    term_string(Changes, Text),
    undo_changes(Tx, Changes).
handle(save_snapshot(File, Position), _, _{saved: true}) :-
    save_snapshot(File, Position).
handle(load_snapshot(File), _, _{position: Position}) :-
    load_snapshot(File, Position).
handle(shutdown, _, _{stopped: true}) :-
    stop_watchdog.
handle(clear, _, _{cleared: true}) :-
    clear_store,
    clear_prefixes,
    forget_compiled.
handle(statistics, _, Stats) :-
    store_statistics(Stats).
handle(neem(Request), _, Reply) :-
    neem_reply(Request, Reply).
handle(archive_due(Cutoff), _, _{episodes: Episodes}) :-
    archive_due(Cutoff, Episodes).
handle(archive_rows(Episode), _, Reply) :-
    (   archive_rows(Episode, Rows, Summary)
    ->  Reply = _{found: true, rows: Rows, summary: Summary}
    ;   Reply = _{found: false}
    ).
handle(load_archived(Episode), Text, _{loaded: N}) :-
    term_string(Records, Text),
    load_archived(Episode, Records),
    length(Records, N).
handle(archived_episodes, _, _{episodes: Episodes}) :-
    findall(E, archived_episode(E, _), Episodes).
handle(show_archived(Episodes), _, _{shown: true}) :-
    show_archived(Episodes).
handle(unload_archived(Episode), _, _{unloaded: true}) :-
    unload_archived(Episode).
handle(arrived_subjects, _, _{subjects: Subjects}) :-
    arrived_subjects(Subjects).
handle(note_returned, Text, _{noted: true}) :-
    term_string(returned(Pairs, Seen), Text),
    note_returned(Pairs, Seen).
handle(archived_summary(Episode), _, Reply) :-
    (   archived_summary(Episode, Summary, Count)
    ->  Reply = _{found: true, summary: Summary, count: Count}
    ;   Reply = _{found: false}
    ).
handle(returned_episodes, _, _{episodes: Rows}) :-
    returned_episodes(Pairs),
    findall([E, N], member(E-N, Pairs), Rows).
handle(query_iris, Text, _{iris: IRIs}) :-
    read_query(Text, Query0, _),
    unwrap(kb_call, Query0, Query1, _, _),
    expand_term_iris(Query1, Query),
    query_iris(Query, IRIs).
handle(gmp(Flag), _, _{gmp: Flag}) :-
    kb_validation:set_gmp(Flag).
handle(configure(StackLimit), _, _{configured: true}) :-
    set_prolog_flag(stack_limit, StackLimit),
    set_prolog_flag(float_overflow, infinity),
    set_prolog_flag(float_undefined, nan).

binding_name(Name = _, Name).

%  A file's prefix that is taken already is not an error: the file's
%  IRIs are full IRIs anyway.

%  The resources a rule file may name: every IRI in a current fact.

known_resource(R) :-
    stored(pos, S, P, O, _, _, _, now),
    (   R = S ; R = P ; atom(O), R = O ),
    sub_atom(R, _, _, _, '#').
known_resource(R) :-
    stored(pos, S, P, O, _, _, _, now),
    (   R = S ; R = P ; atom(O), R = O ),
    \+ sub_atom(R, _, _, _, '#'),
    sub_atom(R, 0, _, _, 'http').

local_name(IRI, Local) :-
    (   sub_atom(IRI, B, 1, _, '#'), \+ ( sub_atom(IRI, B2, 1, _, '#'), B2 > B )
    ->  B1 is B + 1, sub_atom(IRI, B1, _, 0, Local)
    ;   sub_atom(IRI, B, 1, _, '/'), \+ ( sub_atom(IRI, B2, 1, _, '/'), B2 > B )
    ->  B1 is B + 1, sub_atom(IRI, B1, _, 0, Local)
    ),
    Local \== ''.

register_new_prefix(prefix(P, NS)) :-
    atom(P), atom(NS),
    \+ kb_prefix(P, _),
    add_prefix(P, NS).

replay_tx(tx(Tx, Changes), N0, N) :-
    apply_changes(Tx, Changes),
    length(Changes, K),
    N is N0 + K.

%  ASK

ask(Query, Bindings, Limit, AsOf, Now, Explain, Reply) :-
    compile_term(Query, Bindings, Compiled),
    ask_compiled(Compiled, Limit, AsOf, Now, Explain, Reply).

%  ask_compiled(+Compiled, +Limit, +AsOf, +Now, +Explain, -Reply): the
%  answer to a compiled query (kb_prepared).

ask_compiled(compiled(Query, Bindings, FScope), Limit, AsOf, Now, Explain, Reply) :-
    view(AsOf, View),
    new_ctx(View, Now, cover(Now, Now), Explain, Ctx),
    collect(Query, Ctx, Bindings, Limit, FScope, Explain, ValueLists, Supports, State),
    answer(ValueLists, Supports, State, Explain, Limit, Reply).

%! collect(+Query, +Ctx, +Bindings, +Limit, ?FScope, +Explain, -ValueLists, -Supports, -State)
%
%  ValueLists are the distinct true solutions, at most Limit, each the
%  list Bindings with its values; Supports are their supports when
%  explaining, in the same order ([] when not).  State is
%  `state(UnknownSeen, OtherSupport)`, updated by the results that are not
%  true.  With Limit 0 only the truth value is computed.  A query that
%  names no variable has at most one distinct solution, the first true one
%  (its later ones are duplicates, and once one is true the rest of State
%  goes unused), so only that one is looked for (0.8 µs of a ground ask's
%  7 µs in Prolog, issue 21); findall/3 undoes what the evaluation left
%  behind, as it does for the other asks.  Without explanations the
%  solutions are collected without a support each: a smaller copy per
%  solution, and no pairs to split.

collect(Query, Ctx, Bindings, Limit, FScope, Explain, ValueLists, Supports, State) :-
    State = state(false, []),
    (   ( Limit =:= 0 ; Bindings == [] )
    ->  findall(Support,
                once(true_solution(Query, Ctx, Bindings, FScope, Explain, State, _, Support)),
                Supports),
        (   Supports == [] -> ValueLists = [] ; ValueLists = [[]] )
    ;   Explain == false
    ->  Supports = [],
        findall(Values,
                limit(Limit, true_solution(Query, Ctx, Bindings, FScope, Explain,
                                           State, Values, _)),
                Raw),
        (   distinct_list(Raw)
        ->  ValueLists = Raw
        ;   findall(Values,
                    limit(Limit,
                          distinct(Values,
                                   true_solution(Query, Ctx, Bindings, FScope, Explain,
                                                 State, Values, _))),
                    ValueLists)
        )
    ;   findall(Values-Support,
                limit(Limit, true_solution(Query, Ctx, Bindings, FScope, Explain,
                                           State, Values, Support)),
                Raw),
        (   distinct_keys(Raw)
        ->  Solutions = Raw
        ;   findall(Values-Support,
                    limit(Limit,
                          distinct(Values,
                                   true_solution(Query, Ctx, Bindings, FScope, Explain,
                                                 State, Values, Support))),
                    Solutions)
        ),
        pairs_keys_values(Solutions, ValueLists, Supports)
    ).

%  Most answers have no duplicate solutions; only those that do are
%  evaluated again with distinct/2, which costs a hash per solution.
%  sort/2 drops the duplicates of a list, sort/4 on the keys the pairs
%  whose key came before.  No solution or one, as a ground ask has, is
%  distinct without the sort (0.5 µs of a ground ask's 7 µs in Prolog,
%  issue 21).

distinct_list([]) :- !.
distinct_list([_]) :- !.
distinct_list(List) :-
    sort(List, Set),
    length(List, N),
    length(Set, N).

distinct_keys([]) :- !.
distinct_keys([_]) :- !.
distinct_keys(Pairs) :-
    sort(1, @<, Pairs, Set),
    length(Pairs, N),
    length(Set, N).

%  A true result is noted here, not by note_result/4: a call a solution
%  less.

true_solution(Query, Ctx, Bindings, FScope, Explain, State, Values, Support) :-
    eval(Query, Ctx, R),
    (   R = r(true, Si-Un, Support0)
    ->  (   found(Ctx) -> true ; set_found(Ctx) )
    ;   note_result(R, Explain, Bindings, State),
        fail
    ),
    (   var(FScope) -> FScope = [Si, Un] ; true ),
    Values = Bindings,
    (   Explain \== false -> named_support(Bindings, Support0, Support) ; Support = [] ).

%  note_result(+Result, +Explain, +Bindings, !State): a result that is not
%  true noted in State.

note_result(r(Truth, _, Support), Explain, Bindings, State) :-
    (   Truth == unknown -> nb_setarg(1, State, true) ; true ),
    (   Explain \== false
    ->  arg(2, State, Old),
        length(Old, Len),
        (   Len >= 200
        ->  true
        ;   named_support(Bindings, Support, Named),
            append(Old, Named, New),
            nb_setarg(2, State, New)
        )
    ;   true
    ).

%  Explanations name the query's variables as the query did.

named_support(Bindings, Support0, Support) :-
    copy_term(Bindings-Support0, Named-Support),
    maplist(name_variable, Named).

name_variable(Name=Var) :-
    (   var(Var) -> Var = '$VAR'(Name) ; true ).

answer(ValueLists, Supports, state(Unknown, OtherSup), Explain, Limit, Reply) :-
    (   ValueLists \== [] -> Truth = true
    ;   Unknown == true -> Truth = unknown
    ;   Truth = false
    ),
    (   Limit =:= 0 -> SolutionsJSON = []
    ;   ValueLists = [[]|_] -> SolutionsJSON = [_{}]   % the query names no variable
    ;   SolutionsJSON = rows(ValueLists)
    ),
    atom_string(Truth, TruthText),
    Reply0 = _{truth: TruthText, solutions: SolutionsJSON},
    (   Explain \== false
    ->  (   Truth == true -> append(Supports, Items0) ; Items0 = OtherSup ),
        explanation(Truth, Items0, Explanation),
        Reply = Reply0.put(explanation, Explanation)
    ;   Reply = Reply0
    ).

%  A variable the query left unbound (inside findall/3, say) is not
%  part of the solution, as swipl does not print it either.

%  Explanations

explanation(Truth, Items0, _{truth: TruthText, because: Items}) :-
    atom_string(Truth, TruthText),
    exclude(trivial_item(Truth), Items0, Items1),
    list_to_set(Items1, Items2),
    maplist(item_json, Items2, Items).

trivial_item(true, builtin(_)).

item_json(fact(S, P, O, Si, Un, Told), _{fact: F, valid: V, believed_since: T}) :- !,
    spo_json(S, P, O, F), interval_json(Si, Un, V), seconds(Told, T).
item_json(negative_fact(S, P, O, Si, Un, Told),
          _{negative_fact: F, valid: V, believed_since: T}) :- !,
    spo_json(S, P, O, F), interval_json(Si, Un, V), seconds(Told, T).
item_json(closure(S, P, Si, Un, Told), _{closure: _{s: JS, p: JP}, valid: V, believed_since: T}) :- !,
    value_json(S, JS), value_json(P, JP), interval_json(Si, Un, V), seconds(Told, T).
item_json(functional(P), _{functional_property: J}) :- !,
    value_json(P, J).
item_json(missing(A), _{missing: Text}) :- !,
    term_text(A, Text).
item_json(builtin(G), _{builtin: Text}) :- !,
    term_text(G, Text).
item_json(entailed(G), _{entailed: Text}) :- !,
    term_text(G, Text).
item_json(not_entailed(G), _{not_entailed: Text}) :- !,
    term_text(G, Text).
item_json(naf(G, T), _{naf: Text, truth: TT}) :- !,
    term_text(G, Text),
    atom_string(T, TT).
item_json(event_interval(E, B, U), _{event: JE, interval: V}) :- !,
    value_json(E, JE), interval_json(B, U, V).
item_json(rule(definition(Class)), _{definition: J}) :- !,
    value_json(Class, J).
item_json(rule(Label), _{rule: Label}) :- !.
item_json(rule(definition(Class), Inner), J) :- !,
    item_json(Inner, J0),
    value_json(Class, JC),
    J = J0.put(definition, JC).
item_json(rule(Label, Inner), J) :- !,
    item_json(Inner, J0),
    J = J0.put(rule, Label).
item_json(unvalidated(V, Digest), _{unvalidated_model: JD, verification: JV, reason: Reason}) :- !,
    value_json(Digest, JD), value_json(V, JV),
    Reason = "GMP mode: the verdict's learned model is not validated, so its result decides nothing".
item_json(undecided(P), _{undecided: J}) :- !,
    value_json(P, J).
item_json(completed(P), _{completed: J}) :- !,
    value_json(P, J).
item_json(conflict(P, For, Against), _{conflict: J, for: For, against: Against}) :- !,
    value_json(P, J).
item_json(Item, _{item: Text}) :-
    term_text(Item, Text).

seconds(Micros, Seconds) :-
    Seconds is Micros / 1000000.

spo_json(S, P, O, _{s: JS, p: JP, o: JO}) :-
    value_json(S, JS), value_json(P, JP), value_json(O, JO).

interval_json(S, U, [JS, JU]) :-
    time_json(S, JS),
    time_json(U, JU).

time_json(T, "inf") :- number(T), T =:= inf, !.
time_json(T, T).

%  Atoms in explanation texts are written with their prefixes.

term_text(T0, Text) :-
    (   acyclic_term(T0)
    ->  copy_term(T0, T),
        term_variables(T, Free),
        maplist(=('$VAR'('_')), Free),
        compact(T, C),
        format(string(Text), "~W", [C, [quoted(true), portray(false),
                                         numbervars(true), spacing(next_argument),
                                         module(kb_syntax)]])
    ;   Text = "<cyclic term>"
    ).

compact(V, V) :- var(V), !.
compact(A, C) :-
    atom(A), !,
    (   kb_prefix(P, NS), atom_concat(NS, L, A), L \== ''
    ->  C = P:L
    ;   C = A
    ).
compact(T, T) :- atomic(T), !.
compact(T, C) :-
    compound_name_arguments(T, N, Args),
    maplist(compact, Args, CArgs),
    compound_name_arguments(C, N, CArgs).

%  TELL / UNTELL

tell(Op, Query0, Bindings, Tx, _{bindings: B, changes: ChangesText, count: N,
                                 ends_belief: EndsBelief, ended_intervals: Intervals}) :-
    wrapper(Op, Wrapper),
    unwrap(Wrapper, Query0, Query1, QScope, _),
    expand_term_iris(Query1, Query2),
    scoped_query(Query2, QScope, Query),
    new_ctx(now, Tx, cover(Tx, Tx), true, Ctx),
    call(Op, Query, Tx, Ctx, Changes),
    length(Changes, N),
    changes_text(Changes, ChangesText),
    change_flags(Changes, EndsBelief, Intervals),
    (   Op == project
    ->  include([_=V]>>ground(V), Bindings, Bound),
        B = bindings(Bound)
    ;   B = _{}
    ).

wrapper(project, kb_project).
wrapper(unproject, kb_unproject).

changes_text(Changes, Text) :-
    format(string(Text), "~k", [Changes]).

%  change_flags(+Changes, -EndsBelief, -Intervals): whether Changes end a
%  belief (--gmp wants a reason then), and the intervals they give an end
%  in their order (an episode's end is checkpointed), so that the Python
%  side need not read them out of the change text.

change_flags(Changes, EndsBelief, Intervals) :-
    (   memberchk(end(_, _, _, _, _, _, _), Changes)
    ->  EndsBelief = true
    ;   EndsBelief = false
    ),
    iri(soma:hasIntervalEnd, HasEnd),
    findall(I, member(add(pos, I, HasEnd, _, _, _), Changes), Is),
    list_to_set(Is, Intervals).

%  Errors

error_reply(E, _{error: _{type: Type, message: Message}}) :-
    error_type(E, Type),
    (   catch(error_message(E, Message0), _, fail)
    ->  Message = Message0
    ;   Message = "(no message)"
    ).

error_type(error(Formal, _), Type) :-
    nonvar(Formal), !,
    (   atom(Formal) -> Type = Formal ; functor(Formal, Type, _) ).
error_type(time_limit_exceeded, time_limit_exceeded) :- !.
error_type('$aborted', aborted) :- !.
error_type(_, system_error).

error_message(error(existence_error(procedure, PI), _), Message) :-
    !,
    compact(PI, C),
    format(string(Message), "Unknown procedure: ~q is not a TraceKB query predicate", [C]).
error_message(time_limit_exceeded, "Time limit exceeded") :- !.
error_message(error(existence_error(variable, Name), _), Message) :-
    !,
    format(string(Message), "The query has no variable ~w to bind", [Name]).
error_message(error(syntax_error(What), Context), Message) :-
    !,
    (   atom(What) -> atomic_list_concat(Words, '_', What), atomic_list_concat(Words, ' ', Text)
    ;   term_text(What, Text)
    ),
    (   nonvar(Context), Context = stream(_, Line, LinePos, _), integer(LinePos)
    ->  Column is LinePos + 1,
        format(string(Message), "Syntax error at line ~w, column ~w: ~w", [Line, Column, Text])
    ;   format(string(Message), "Syntax error: ~w", [Text])
    ).
error_message(E, Message) :-
    catch(( '$messages':translate_message(E, Lines, []),
            lines_string(Lines, Message0) ), _, fail),
    !,
    Message = Message0.
error_message(E, Message) :-
    term_text(E, Message).

lines_string(Lines, String) :-
    with_output_to(string(Raw), print_lines(Lines)),
    split_string(Raw, " \t\n", " \t\n", Words0),
    exclude(==(""), Words0, Words),
    atomic_list_concat(Words, ' ', Atom),
    atom_string(Atom, String).

print_lines([]).
print_lines([H|T]) :-
    (   H = Fmt-Args -> format(Fmt, Args)
    ;   H == nl -> write(' ')
    ;   atom(H) -> format(H)
    ;   H = ansi(_, Fmt, Args) -> format(Fmt, Args)
    ;   H = url(Loc) -> write(Loc)
    ;   true
    ),
    print_lines(T).

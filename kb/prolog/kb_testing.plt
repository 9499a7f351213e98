/*  TraceKB: helpers shared by the plunit tests of kb/prolog.

    Not a test file of its own: each `kb_*.plt` includes it inside its
    test unit, so the helpers are local to the unit and any number of
    test files can be loaded into one process.  It has no kb_testing.pl,
    so plunit's load_test_files/1 never loads it by itself, and
    tests/test_prolog_units.py runs only the .plt files of modules.

    The helpers go through the engine's own entry points: kb_api's tell
    and ask (the path of a TELL and an ASK after the request text is
    read), kb_store:apply_changes/2 for rules and definitions, and
    kb_store:clear_store/0 between tests.
*/

%  fresh: an empty store, no added prefixes, a fresh transaction clock,
%  and the float flags the bridge configures (kb_api, `configure`).

fresh :-
    set_prolog_flag(float_overflow, infinity),
    set_prolog_flag(float_undefined, nan),
    kb_store:clear_store,
    kb_terms:clear_prefixes,
    nb_setval(kb_test_tx, 1000.0).

next_tx(Tx) :-
    nb_getval(kb_test_tx, Tx0),
    Tx is Tx0 + 1,
    nb_setval(kb_test_tx, Tx).

%  tell(+Text): kb_project of the query text, as a TELL does.

tell(Text) :-
    kb_syntax:read_query(Text, Query, Bindings),
    next_tx(Tx),
    once(kb_api:tell(project, Query, Bindings, Tx, _)).

%  untell(+Text): kb_unproject of the query text.

untell(Text) :-
    kb_syntax:read_query(Text, Query, Bindings),
    next_tx(Tx),
    once(kb_api:tell(unproject, Query, Bindings, Tx, _)).

%  load(+Items): terminology items (rule/3, definition/2, defined/2, with
%  prefixed names) stored as an ontology file's are.

load(Items0) :-
    kb_terms:expand_term_iris(Items0, Items),
    next_tx(Tx),
    once(kb_store:apply_changes(Tx, Items)).

%  ask(+Text, -Truth): the truth of the query text, as an ASK answers it.
%  ask(+Text, -Truth, -Solutions): and its solutions, each a list of
%  Name=Value.  ask_at(+Text, +AsOf, -Truth): as of a transaction time.

ask(Text, Truth) :-
    ask(Text, Truth, _).

ask(Text, Truth, Solutions) :-
    ask_reply(Text, none, false, Reply),
    atom_string(Truth, Reply.truth),
    (   Reply.solutions = rows(Solutions) -> true ; Solutions = [] ).

ask_at(Text, AsOf, Truth) :-
    ask_reply(Text, AsOf, false, Reply),
    atom_string(Truth, Reply.truth).

%  explained(+Text, -Truth, -Because): the explanation's items, as dicts.

explained(Text, Truth, Because) :-
    ask_reply(Text, none, true, Reply),
    atom_string(Truth, Reply.explanation.truth),
    Because = Reply.explanation.because.

ask_reply(Text, AsOf, Explain, Reply) :-
    kb_syntax:read_query(Text, Query, Bindings),
    get_time(Now),
    once(kb_api:memoised(kb_api:ask(Query, Bindings, 100, AsOf, Now, Explain, Reply))).

%  values(+Text, +Name, -Values): the sorted values of variable Name in
%  the query's true solutions.

values(Text, Name, Values) :-
    ask(Text, _, Solutions),
    findall(V, ( member(S, Solutions), memberchk(Name=V, S) ), Vs),
    msort(Vs, Values).

%  refusal(+Text, -Type): the kind of error the ask of Text raises.

refusal(Text, Type) :-
    catch(( ask(Text, _), Type = none ),
          error(Formal, _),
          ( atom(Formal) -> Type = Formal ; functor(Formal, Type, _) )).

%  iri(+Prefixed, -IRI)

iri(Prefixed, IRI) :-
    kb_terms:expand_resource(Prefixed, IRI).

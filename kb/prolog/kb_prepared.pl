/*  TraceKB: query texts compiled once, and parameters bound as terms.
*/
:- module(kb_prepared,
          [ compiled_query/2,         % +Text, -Compiled
            prepared_query/2,         % +Text, -Compiled
            compile_term/3,           % +Query, +Bindings, -Compiled
            bind_values/3,            % +Compiled0, +ValuesText, -Compiled
            forget_compiled/0,
            unwrap/5,                 % +Wrapper, +Query, -Goal, -QScope, -FScope
            scoped_query/3            % +Goal, ?QScope, -Scoped
          ]).
:- use_module(library(apply)).
:- use_module(library(error)).
:- use_module(library(lists)).
:- use_module(kb_syntax).
:- use_module(kb_terms, [expand_term_iris/2, prefix_generation/1]).
:- use_module(kb_store, [terminology_generation/1]).
:- use_module(kb_whitelist, [check_goal/1]).

/** <module> Compiled queries: the parse memo and bound parameters

An ask's text is read (kb_syntax), taken out of its kb_call wrapper, its
prefixed names expanded (kb_terms) and checked against the whitelist
(kb_whitelist) before it is evaluated.  That is a third of a short ask.
compiled_query/2 does it once per text and keeps the result, the
`compiled(Query, Bindings, FactScope)` term, in a memo keyed by the exact
text, from the third time the text is asked on.  The memo is
bounded: two epochs of at most 2048 texts each; a text found in the older
epoch moves to the current one, and when the current one is full the
older is dropped, so the texts asked in the last 2048 new ones stay (a
cheap approximation of least-recently-used).  A memo is
valid for the prefixes and the rules it was compiled under: each entry
notes the prefix generation (kb_terms) and the terminology generation
(kb_store, which a rule file's load changes), and an entry of another
generation is compiled anew.

A prepared ask (QUERY_LANGUAGE.md, section "Prepared asks") is the
compiled text with values bound to some of its variables by bind_values/3.
An IRI or a string value is made an atom or a string as it is, without
reading it; any other is read as a term of its own and must be a value (a
number, a typed literal, a prefixed name or a list of values).  They are
unified with the variables of the compiled query, never written into its
text, so no value can become query text; the query is checked against the
whitelist again once bound, for a value in a goal's place.
*/

:- dynamic compiled_/5.               % Hash, Text, Generation, Epoch, Compiled

memo_capacity(2048).

%! compiled_query(+Text, -Compiled) is det.
%
%  Compiled is the compiled form of the query text Text (see the module
%  header), from the memo when it holds Text for the current generation.
%  A text is remembered the third time it is asked: remembering costs an
%  assert, which most texts, asked once or twice (an action's feasibility
%  before it runs), would pay for nothing.
%  @error as read_query/3, expand_term_iris/2 and check_goal/1.

compiled_query(Text, Compiled) :-
    compiled_query(Text, Compiled, repeated).

%! prepared_query(+Text, -Compiled) is det.
%
%  As compiled_query/2, remembering Text at once: it is to be asked again.

prepared_query(Text, Compiled) :-
    compiled_query(Text, Compiled, at_once).

compiled_query(Text, Compiled, Admit) :-
    term_hash(Text, Hash),
    (   ( Admit == at_once ; asked_before(Hash) )
    ->  generation(Generation),
        (   compiled_(Hash, Text, Generation, Epoch, Compiled0)
        ->  Compiled = Compiled0,
            get_flag(kb_compiled_epoch, Current),
            (   Epoch == Current
            ->  true
            ;   remember(Hash, Text, Generation, Compiled0)
            )
        ;   compile_text(Text, Compiled),
            remember(Hash, Text, Generation, Compiled)
        )
    ;   compile_text(Text, Compiled)
    ).

compile_text(Text, Compiled) :-
    read_query(Text, Query, Bindings),
    compile_term(Query, Bindings, Compiled).

generation(g(Prefixes, Terminology)) :-
    prefix_generation(Prefixes),
    terminology_generation(Terminology).

%  asked_before(+Hash): a text of this hash was asked twice before, as far
%  as a table of 4096 slots (one per thread, in a global variable, changed
%  in place) remembers: a slot holds the last hash asked once, or -1-Hash
%  for one asked twice; else the ask is noted.  A text not asked twice
%  before is not looked up in the memo either: it can be there only if its
%  slot was taken since, and then it is compiled again until it is noted
%  twice once more.

asked_before(Hash) :-
    (   nb_current(kb_seen_texts, Table)
    ->  true
    ;   functor(Table0, seen, 4096),
        nb_setval(kb_seen_texts, Table0),
        nb_getval(kb_seen_texts, Table)
    ),
    Slot is Hash mod 4096 + 1,
    arg(Slot, Table, Seen),
    Twice is -1 - Hash,
    (   Seen == Twice
    ->  true
    ;   Seen == Hash
    ->  nb_setarg(Slot, Table, Twice),
        fail
    ;   nb_setarg(Slot, Table, Hash),
        fail
    ).

remember(Hash, Text, Generation, Compiled) :-
    memo_capacity(Capacity),
    flag(kb_compiled_count, Count, Count + 1),
    (   Count >= Capacity
    ->  flag(kb_compiled_epoch, Epoch0, Epoch0 + 1),
        Older is Epoch0 - 1,
        retractall(compiled_(_, _, _, Older, _)),
        set_flag(kb_compiled_count, 1)
    ;   true
    ),
    get_flag(kb_compiled_epoch, Epoch),
    assertz(compiled_(Hash, Text, Generation, Epoch, Compiled)).

%! forget_compiled is det.
%
%  Empties the memo (a store cleared, a knowledge base opened anew).

forget_compiled :-
    retractall(compiled_(_, _, _, _, _)),
    set_flag(kb_compiled_count, 0).

%! compile_term(+Query, +Bindings, -Compiled) is det.
%
%  Compiled is `compiled(Goal, Bindings, FactScope)`: Query (as read, with
%  the variables Bindings names) out of its kb_call wrapper, its IRIs
%  expanded, its query scope applied, checked against the whitelist.

compile_term(Query0, Bindings, compiled(Query, Bindings, FScope)) :-
    unwrap(kb_call, Query0, Query1, QScope, FScope),
    expand_term_iris(Query1, Query2),
    scoped_query(Query2, QScope, Query),
    check_goal(Query).

%! unwrap(+Wrapper, +Query, -Goal, -QScope, -FScope) is det.
%
%  kb_call(G), kb_call(G, QueryScope), kb_call(G, QueryScope, FactScope)
%  and the bare G are all accepted (Wrapper is kb_call, kb_project or
%  kb_unproject).  A scope is an interval [Since,Until].

unwrap(Wrapper, Query, G, QScope, FScope) :-
    (   compound(Query), compound_name_arguments(Query, Wrapper, Args)
    ->  (   Args = [G] -> true
        ;   Args = [G, QScope] -> true
        ;   Args = [G, QScope, FScope] -> true
        ;   length(Args, N), existence_error(procedure, Wrapper/N)
        )
    ;   G = Query
    ).

%! scoped_query(+Goal, ?QScope, -Scoped) is det.

scoped_query(G, QScope, G) :-
    var(QScope),
    !.
scoped_query(G, QScope, G during QScope).

%! bind_values(+Compiled0, +Values, -Compiled) is det.
%
%  Compiled is Compiled0 with the values of Values bound to the query's
%  variables of those names, which leave its solutions.  Values is a
%  string of fields separated by the character 0x1F, three per value:
%  the variable's name, a kind and the value's text.  Kind `i` makes the
%  text an atom (an IRI), `s` a string, and `t` reads the text as a term,
%  which must be a value (value_term/1): a number, a typed literal, a
%  list of values.  No text of kind `i` or `s` is read at all.
%  @error domain_error(bindings, Values) when the fields are not so
%  @error syntax_error when a text of kind `t` is not one term
%  @error type_error(binding_value, V) for a term that is not a value
%  @error existence_error(variable, Name) for a name the query has not
%  @error permission_error(bind, variable, Name) for a name bound twice

bind_values(compiled(Query, Bindings0, FScope), Values, compiled(Query, Bindings, FScope)) :-
    must_be(string, Values),
    (   Values == ""
    ->  Fields = []
    ;   split_string(Values, "\x1F\", "", Fields)
    ),
    bind_fields(Fields, Values, Bindings0),
    exclude(bound_binding, Bindings0, Bindings),
    check_goal(Query).

bind_fields([], _, _) :-
    !.
bind_fields([Name, Kind, Text|Fields], Values, Bindings) :-
    !,
    field_value(Kind, Text, Value),
    atom_string(Var0, Name),
    (   memberchk(Var0 = Var, Bindings)
    ->  true
    ;   existence_error(variable, Var0)
    ),
    (   var(Var)
    ->  Var = Value
    ;   permission_error(bind, variable, Var0)
    ),
    bind_fields(Fields, Values, Bindings).
bind_fields(_, Values, _) :-
    domain_error(bindings, Values).

field_value("i", Text, IRI) :- !,
    atom_string(IRI, Text).
field_value("s", Text, Text) :- !.
field_value("t", Text, Value) :- !,
    read_options(Vars, Options),
    read_term_from_atom(Text, Value0, Options),
    (   Vars == [], value_term(Value0)
    ->  expand_term_iris(Value0, Value)
    ;   type_error(binding_value, Value0)
    ).
field_value(Kind, _, _) :-
    domain_error(binding_kind, Kind).

bound_binding(_ = Value) :-
    nonvar(Value).

%  value_term(@Term): Term is a value a parameter may take; nothing that
%  could be a goal but an atom, which is an IRI.

value_term(V) :-
    var(V), !, fail.
value_term(V) :-
    atomic(V), !.
value_term(Lexical ^^ Type) :- !,
    atomic(Lexical),
    resource_term(Type).
value_term(Prefix : Local) :- !,
    atom(Prefix),
    atomic(Local).
value_term(List) :-
    is_list(List),
    maplist(value_term, List).

resource_term(T) :-
    atom(T), !.
resource_term(Prefix : Local) :-
    atom(Prefix),
    atomic(Local).

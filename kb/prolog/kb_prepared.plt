/*  Tests of kb_prepared.pl: the memo of compiled query texts, bound values.
*/
:- use_module(library(plunit)).
:- use_module(kb_api).
:- use_module(kb_prepared).
:- use_module(kb_syntax, [op(_, _, _)]).

:- begin_tests(kb_prepared).

:- include('kb_testing.plt').

refused(Goal, Formal) :-
    catch(( Goal, Formal = none ), error(Formal, _), true).

memo_size(N) :-
    aggregate_all(count, kb_prepared:compiled_(_, _, _, _, _), N).

test(a_text_compiles_to_the_same_term_from_the_memo) :-
    fresh, forget_compiled,
    Text = "kb_call(triple(rdf:type, P, X), [1, 2])",
    compiled_query(Text, C1),
    compiled_query(Text, C2),
    memo_size(N0), assertion(N0 == 0),
    compiled_query(Text, C3),
    memo_size(N1), assertion(N1 == 1),
    compiled_query(Text, C4),
    memo_size(N2), assertion(N2 == 1),
    assertion(C1 =@= C2), assertion(C2 =@= C3), assertion(C3 =@= C4),
    C1 = compiled(Goal, Bindings, _),
    iri(rdf:type, Type),
    assertion(Goal =@= (triple(Type, _, _) during [1, 2])),
    assertion(Bindings = ['P'=_, 'X'=_]).
test(each_copy_has_its_own_variables) :-
    fresh, forget_compiled,
    compiled_query("triple(a, b, X)", compiled(triple(_, _, X1), _, _)),
    X1 = bound,
    compiled_query("triple(a, b, X)", compiled(triple(_, _, X2), _, _)),
    assertion(var(X2)).
test(a_prefix_change_invalidates_the_memo) :-
    fresh, forget_compiled,
    kb_terms:add_prefix(ex, 'http://example.org/'),
    prepared_query("triple(ex:a, ex:b, X)", compiled(triple(S, _, _), _, _)),
    assertion(S == 'http://example.org/a'),
    kb_terms:clear_prefixes,
    refused(compiled_query("triple(ex:a, ex:b, X)", _), E),
    assertion(E == existence_error(prefix, ex)).
test(a_rule_change_compiles_the_text_anew) :-
    fresh, forget_compiled,
    prepared_query("triple(a, b, X)", _),
    load([rule("R", triple(X, tracebot:q, Y), [triple(X, tracebot:p, Y)])]),
    compiled_query("triple(a, b, X)", _),
    aggregate_all(count, kb_prepared:compiled_(_, "triple(a, b, X)", _, _, _), N),
    assertion(N == 2).
test(refused_texts_are_not_remembered) :-
    fresh, forget_compiled,
    refused(prepared_query("shell(ls)", _), E),
    assertion(E == existence_error(procedure, shell/1)),
    memo_size(N), assertion(N == 0).
test(the_memo_is_bounded) :-
    fresh, forget_compiled,
    kb_prepared:memo_capacity(Capacity),
    Texts is 3 * Capacity,
    forall(between(1, Texts, I),
           ( format(string(T), "triple(a, b, ~w)", [I]), prepared_query(T, _) )),
    memo_size(N),
    assertion(N =< 2 * Capacity),
    assertion(N >= Capacity).
test(a_text_asked_again_stays_in_the_memo) :-
    fresh, forget_compiled,
    kb_prepared:memo_capacity(Capacity),
    prepared_query("triple(kept, b, X)", _),
    forall(between(1, Capacity, I),
           ( format(string(T), "triple(a, b, ~w)", [I]),
             prepared_query(T, _),
             compiled_query("triple(kept, b, X)", _) )),
    assertion(kb_prepared:compiled_(_, "triple(kept, b, X)", _, _, _)).
values(Fields, Text) :-
    atomic_list_concat(Fields, '\x1F\', Atom),
    atom_string(Atom, Text).

test(values_are_bound_and_leave_the_solutions) :-
    fresh, forget_compiled,
    compiled_query("triple(S, p, O)", C0),
    values(['S', i, 'http://example.org/s', 'O', s, 'x), halt, (y'], Values),
    bind_values(C0, Values, C),
    C = compiled(Goal, Bindings, _),
    assertion(Goal == triple('http://example.org/s', p, "x), halt, (y")),
    assertion(Bindings == []).
test(no_values_bind_nothing) :-
    fresh, forget_compiled,
    compiled_query("triple(S, p, O)", C0),
    bind_values(C0, "", compiled(_, Bindings, _)),
    assertion(Bindings = ['S'=_, 'O'=_]).
test(term_values_are_read_and_normalised) :-
    fresh, forget_compiled,
    compiled_query("triple(S, p, O)", C0),
    values(['S', t, 'rdf:type', 'O', t, '\'5\'^^xsd:integer'], Values),
    bind_values(C0, Values, compiled(Goal, _, _)),
    iri(rdf:type, Type),
    assertion(Goal == triple(Type, p, 5)).
test(a_value_is_never_a_goal) :-
    fresh, forget_compiled,
    compiled_query("G", C0),
    values(['G', t, 'shell(ls)'], V1),
    refused(bind_values(C0, V1, _), E1),
    assertion(E1 == type_error(binding_value, shell(ls))),
    values(['G', i, halt], V2),
    refused(bind_values(C0, V2, _), E2),
    assertion(E2 == existence_error(procedure, halt/0)),
    values(['G', t, 'X'], V3),
    refused(bind_values(C0, V3, _), E3),
    assertion(E3 = type_error(binding_value, _)),
    values(['G', t, 'a), halt, (b'], V4),
    refused(bind_values(C0, V4, _), E4),
    assertion(E4 = syntax_error(_)).
test(bad_bindings_are_refused) :-
    fresh, forget_compiled,
    compiled_query("triple(S, p, O)", C0),
    values(['Q', i, a], V1),
    refused(bind_values(C0, V1, _), E1),
    assertion(E1 == existence_error(variable, 'Q')),
    values(['S', i, a, 'S', i, b], V2),
    refused(bind_values(C0, V2, _), E2),
    assertion(E2 == permission_error(bind, variable, 'S')),
    values(['S', i], V3),
    refused(bind_values(C0, V3, _), E3),
    assertion(E3 = domain_error(bindings, _)),
    values(['S', x, a], V4),
    refused(bind_values(C0, V4, _), E4),
    assertion(E4 == domain_error(binding_kind, "x")).

:- end_tests(kb_prepared).

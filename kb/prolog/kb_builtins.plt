/*  Tests of kb_builtins.pl: the SWRL built-ins as the term builtin/2.
*/
:- use_module(library(plunit)).
:- use_module(kb_api).
:- use_module(kb_syntax, [op(_, _, _)]).

:- begin_tests(kb_builtins).

:- include('kb_testing.plt').

value(Text, Value) :-
    values(Text, 'R', [Value]).

test(arithmetic_computes_its_first_argument) :-
    fresh,
    value("builtin(add, [R, 2, 3])", 5),
    value("builtin(subtract, [R, 2, 3])", -1),
    value("builtin(multiply, [R, 2, '1.5'^^xsd:decimal])", M), assertion(M =:= 3.0),
    value("builtin(mod, [R, 7, 3])", 1),
    value("builtin(pow, [R, 2, 10])", 1024),
    value("builtin(abs, [R, -4])", 4).
test(arithmetic_checks_a_bound_result) :-
    fresh,
    ask("builtin(add, [5, 2, 3])", true),
    ask("builtin(add, [6, 2, 3])", false).
test(comparisons_are_by_value) :-
    fresh,
    ask("builtin(equal, [0, '0'^^xsd:int])", true),
    ask("builtin(notEqual, [1, 2])", true),
    ask("builtin(lessThan, [1, 2])", true),
    ask("builtin(lessThanOrEqual, [2, 2])", true),
    ask("builtin(greaterThan, [1, 2])", false),
    ask("builtin(greaterThanOrEqual, [1, 2])", false).
test(text_builtins) :-
    fresh,
    value("builtin(stringConcat, [R, \"ab\", cd])", "abcd"),
    value("builtin(stringConcat, [R, \"lot-\", 42])", "lot-42"),
    value("builtin(stringLength, [R, \"abc\"])", 3),
    value("builtin(upperCase, [R, \"abc\"])", "ABC"),
    value("builtin(lowerCase, [R, \"ABC\"])", "abc"),
    ask("builtin(contains, [\"needle cap\", \"cap\"])", true),
    ask("builtin(startsWith, [\"needle cap\", \"cap\"])", false),
    ask("builtin(endsWith, [\"needle cap\", \"cap\"])", true),
    ask("builtin(equal, [\"a\", a])", true).
test(boolean_not) :-
    fresh,
    ask("builtin(booleanNot, [R, true^^xsd:boolean]), R == false^^xsd:boolean", true).
test(an_unknown_builtin_is_an_existence_error) :-
    fresh,
    refusal("builtin(frobnicate, [1])", Type),
    assertion(Type == existence_error).
test(an_unbound_input_is_an_instantiation_error_at_the_top) :-
    fresh,
    refusal("builtin(add, [R, X, 1])", Type),
    assertion(Type == instantiation_error).
test(an_unbound_input_after_an_unknown_atom_is_unknown) :-
    fresh,
    ask("triple(a, tracebot:weight, X), builtin(greaterThan, [X, 1])", unknown).
test(computing_builtins_name_their_result_first) :-
    assertion(kb_builtins:computing_builtin(add)),
    assertion(\+ kb_builtins:computing_builtin(lessThan)).

:- end_tests(kb_builtins).

/*  TraceKB: query syntax.
*/
:- module(kb_syntax,
          [ read_query/3,             % +Text, -Term, -Bindings
            read_options/2,           % -Vars, -Options
            op(800, xfx, during),
            op(800, xfx, since),
            op(800, xfx, until),
            op(650, xfx, ^^)
          ]).
:- use_module(library(error)).
:- use_module(library(apply)).

/** <module> Reading query text

Queries are Prolog terms read with read_term/3 under the operators of the
query language: KnowRob's scope operators `during`, `since` and `until`
and rdf11's `^^` for typed literals.  Strings in double quotes are
strings.  Text is read, never consulted, so no directive can run.
*/

%! read_query(+Text, -Term, -Bindings) is det.
%
%  Reads Text as one term.  Bindings is a list Name=Var of the named
%  variables, without the `_`-prefixed ones.
%  @error syntax_error(What) when Text is not one term.

read_query(Text, Term, Bindings) :-
    must_be(string, Text),
    (   read_whole_text(Text, Term0, Vars)
    ->  Term = Term0
    ;   read_query_clause(Text, Term, Vars)
    ),
    (   Vars == []
    ->  Bindings = []
    ;   exclude(underscore_binding, Vars, Bindings)
    ).

%  Most query texts are short, one term and nothing after it:
%  read_term_from_atom/3 reads them in C without a stream, a third faster
%  than the stream and the second read that proves nothing follows (2.0
%  against 3.0 µs for a ground triple of three IRIs).  It reads the first
%  term only, up to a full stop (a `.` before layout, `%` or the end) or
%  the end of the text.  A text with neither a `.` nor a `%` (a query of
%  prefixed names) is therefore one term if it reads at all, and is read
%  without term positions, which cost a quarter of the read (0.7 of 2.6
%  µs for `triple(ex:s12, ex:p0, X)`, issue 21).  Another short text (the
%  dots of IRIs) is taken when only layout follows the term's end, which
%  its positions tell.  The positions cost more than the stream saves in
%  long texts (a tell of 1000 facts reads 10% slower), which take the
%  stream.  Anything else (a full stop, a comment, a second term, a
%  syntax error) takes the stream, which decides, and whose errors say
%  where.

read_whole_text(Text, Term, Vars) :-
    string_length(Text, Length),
    Length =< 2000,
    read_options(Vars, Options),
    (   no_stop(Text)
    ->  catch(read_term_from_atom(Text, Term, Options),
              error(syntax_error(_), _), fail),
        Term \== end_of_file
    ;   read_first_term(Text, Length, Options, Term)
    ).

read_first_term(Text, Length, Options, Term) :-
    catch(read_term_from_atom(Text, Term, [subterm_positions(Position)|Options]),
          error(syntax_error(_), _), fail),
    Term \== end_of_file,
    arg(2, Position, End),
    (   End =:= Length
    ->  true
    ;   sub_string(Text, End, _, 0, Rest),
        split_string(Rest, "", " \t\r\n", [""])
    ).

%  no_stop(+Text): Text has no `.`, so no full stop, and no `%`, so no
%  line comment (which the stream's appended full stop would be part of:
%  `a % note` is a syntax error there, and stays one).
%  sub_atom_icasechk/3 finds a character in C (0.06 µs in a text of 25);
%  split_string/4 or sub_string/5, to look at the character after each dot
%  as well, took 0.8 µs in a text of three IRIs, more than their positions
%  cost.

no_stop(Text) :-
    \+ sub_atom_icasechk(Text, _, '.'),
    \+ sub_atom_icasechk(Text, _, '%').

read_query_clause(Text, Term, Vars) :-
    terminated(Text, Clause),
    open_string(Clause, In),
    catch(read_query_stream(In, Term, Vars), Error, ( close(In), throw(Error) )),
    close(In).

%! read_options(-Vars, -Options) is det.
%
%  The read_term/2 options of query text: its variable names as Vars,
%  strings for double quotes, no cycles or dotted lists, this module's
%  operators.

read_options(Vars, [ variable_names(Vars),
                     syntax_errors(error),
                     double_quotes(string),
                     backquoted_string(false),
                     module(kb_syntax),
                     cycles(false),
                     dotlists(false)
                   ]).

read_query_stream(In, Term, Vars) :-
    read_options(Vars, Options),
    read_term(In, Term0, Options),
    (   Term0 == end_of_file
    ->  syntax_error(empty_query)
    ;   true
    ),
    read_term(In, Rest, [syntax_errors(error), module(kb_syntax)]),
    (   Rest == end_of_file
    ->  Term = Term0
    ;   syntax_error(more_than_one_term)
    ).

%  The full stop is optional, as in KnowRob's query strings.  Most texts
%  end in neither a stop nor layout, and are told so by their last
%  character.

terminated(Text, Clause) :-
    string_length(Text, Length),
    (   Length > 0,
        string_code(Length, Text, Last),
        Last \== 0'.,
        \+ code_type(Last, space)
    ->  string_concat(Text, " .", Clause)
    ;   split_string(Text, "", " \t\r\n", [Trimmed]),
        (   sub_string(Trimmed, _, 1, 0, ".")
        ->  Clause = Trimmed
        ;   string_concat(Trimmed, " .", Clause)
        )
    ).

underscore_binding(Name=_) :-
    sub_atom(Name, 0, 1, _, '_').

/*  TraceKB: wall-clock limits for requests.
*/
:- module(kb_limits,
          [ call_with_deadline/2,     % +Seconds, :Goal
            stop_watchdog/0
          ]).
:- use_module(library(error)).

/** <module> Request time limits

call_with_time_limit/2 of library(time) costs about 11 µs per call on this
machine, a quarter of a whole simple query, because every call wakes the
alarm scheduler thread.  Requests here run under a deadline that one
watchdog thread checks every 10 ms instead: a request only sets its
engine's deadline flag (a global flag, which the watchdog can read), and
the watchdog signals an engine whose deadline has passed.  The signalled
engine checks its own current deadline, so a late signal never hits the
next request.  Limits are thus enforced to within about 10 ms.
*/

:- meta_predicate call_with_deadline(+, 0).

:- dynamic engine_/2.                 % Thread, DeadlineFlag

%! call_with_deadline(+Seconds, :Goal) is semidet.
%
%  Runs Goal once; throws `time_limit_exceeded` when it runs longer than
%  Seconds of wall-clock time.

call_with_deadline(Seconds, Goal) :-
    (   number(Seconds),
        Seconds > 0
    ->  true
    ;   must_be(number, Seconds),
        domain_error(positive_time_limit, Seconds)
    ),
    ensure_watchdog,
    deadline_flag(Flag),
    get_flag(Flag, Outer),
    get_time(Now),
    Deadline is Now + Seconds,
    setup_call_cleanup(
        set_flag(Flag, Deadline),
        once(Goal),
        set_flag(Flag, Outer)).

%  An engine's deadline is its flag, a global flag so that the watchdog
%  can read it; 0 is none.  The engine keeps the flag's name in a global
%  variable.

deadline_flag(Flag) :-
    nb_current(kb_deadline_flag, Flag),
    !.
deadline_flag(Flag) :-
    thread_self(Me),
    thread_property(Me, id(Id)),
    atom_concat(kb_deadline_, Id, Flag),
    set_flag(Flag, 0),
    assertz(engine_(Me, Flag)),
    nb_setval(kb_deadline_flag, Flag).

%  Every request checks that the watchdog runs.  The watchdog keeps the
%  flag kb_watchdog_up at 1 while it runs, so that the check reads a flag
%  instead of looking the thread up (with must_be/2 gone from the common
%  path, 2 µs of a ground ask run cold: bench/RESULTS.md, session 10).

ensure_watchdog :-
    get_flag(kb_watchdog_up, 1),
    !.
ensure_watchdog :-
    catch(thread_property(kb_watchdog, status(running)), _, fail),
    !.
ensure_watchdog :-
    with_mutex(kb_watchdog,
               (   catch(thread_property(kb_watchdog, status(running)), _, fail)
               ->  true
               ;   thread_create(watch, _, [alias(kb_watchdog)])
               )).

%! stop_watchdog is det.
%
%  Ends the watchdog thread, so that Prolog can halt cleanly.

stop_watchdog :-
    (   catch(thread_signal(kb_watchdog, throw(stop)), _, fail)
    ->  catch(thread_join(kb_watchdog, _), _, true)
    ;   true
    ).

watch :-
    setup_call_cleanup(set_flag(kb_watchdog_up, 1),
                       catch(watch_loop, stop, true),
                       set_flag(kb_watchdog_up, 0)).

watch_loop :-
    repeat,
    sleep(0.01),
    get_time(Now),
    forall(( engine_(Thread, Flag),
             get_flag(Flag, Deadline),
             Deadline > 0,
             Now > Deadline ),
           signal_engine(Thread)),
    fail.

signal_engine(Thread) :-
    catch(thread_signal(Thread, kb_limits:expire), _, forget_engine(Thread)).

%  An engine whose thread has ended is forgotten.

forget_engine(Thread) :-
    (   catch(thread_property(Thread, status(running)), _, fail)
    ->  true
    ;   retractall(engine_(Thread, _))
    ).

%  Runs in the signalled engine.

expire :-
    (   nb_current(kb_deadline_flag, Flag),
        get_flag(Flag, Deadline),
        Deadline > 0,
        get_time(Now),
        Now > Deadline
    ->  throw(time_limit_exceeded)
    ;   true
    ).

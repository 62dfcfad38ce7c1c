"""emg_ankle_control.processes: real child processes that stop on SIGINT, ignore it, hang, die,
never print their ready line, or leave a process behind in their group."""
from __future__ import annotations

import signal
import subprocess
import sys
import textwrap

import pytest

from emg_ankle_control import processes
from emg_ankle_control.processes import Child, ProcessError

#: every test here starts children (tiers.py): integration
pytestmark = pytest.mark.usefixtures('child_processes')

# short waits keep the test quick; what is asserted is which signal ended each child
WAITS = (1.0, 1.0, 5.0)


IMPORTS = 'import os, signal, sys, time\n'


def _python(tmp_path, name: str, body: str) -> Child:
    """A child interpreter running ``body`` (after :data:`IMPORTS`)."""
    return Child.start(name, [sys.executable, '-u', '-c', IMPORTS + textwrap.dedent(body)],
                       tmp_path / f'{name}.log')


# prints its ready line, then runs until told to stop; exits 0 on SIGINT, as a node does
OBEDIENT = '''
signal.signal(signal.SIGINT, lambda *_: sys.exit(0))
print('ready')
time.sleep(60)
'''
IGNORES_SIGINT = '''
signal.signal(signal.SIGINT, signal.SIG_IGN)
print('ready')
time.sleep(60)
'''
HANGS = '''
signal.signal(signal.SIGINT, signal.SIG_IGN)
signal.signal(signal.SIGTERM, signal.SIG_IGN)
print('ready')
time.sleep(60)
'''


def test_a_child_that_stops_on_sigint_gets_nothing_else(tmp_path):
    child = _python(tmp_path, 'obedient', OBEDIENT)
    child.wait_ready('ready', 30.0)
    reports = []
    assert processes.stop({child.name: child.pid}, WAITS, report=reports.append) == {
        'obedient': signal.SIGINT}
    assert child.process.wait() == 0
    assert reports == []


def test_a_child_that_ignores_sigint_ends_on_sigterm(tmp_path):
    child = _python(tmp_path, 'deaf', IGNORES_SIGINT)
    child.wait_ready('ready', 30.0)
    reports = []
    assert child.stop(WAITS, report=reports.append) == -signal.SIGTERM
    assert child.ended_on == signal.SIGTERM
    assert reports == ['deaf did not stop within 1 s of SIGINT: SIGTERM']


def test_a_child_that_hangs_is_killed(tmp_path):
    child = _python(tmp_path, 'hung', HANGS)
    child.wait_ready('ready', 30.0)
    reports = []
    ended = processes.stop({child.name: child.pid}, WAITS, report=reports.append)
    assert ended == {'hung': signal.SIGKILL}
    assert child.process.wait() == -signal.SIGKILL
    assert reports == ['hung did not stop within 1 s of SIGINT: SIGTERM',
                       'hung did not stop within 1 s of SIGTERM: SIGKILL']


def test_a_child_that_died_is_sent_nothing(tmp_path):
    child = _python(tmp_path, 'dies', 'sys.exit(3)')
    child.process.wait()
    reports = []
    assert processes.stop({child.name: child.pid}, WAITS, report=reports.append) == {'dies': 0}
    assert child.stop(WAITS, report=reports.append) == 3
    assert child.ended_on == 0
    assert reports == []


def test_a_child_that_dies_before_its_ready_line_is_an_error(tmp_path):
    child = _python(tmp_path, 'dies', 'print("starting"); sys.exit(3)')
    with pytest.raises(ProcessError, match=r"^dies exited with status 3 before 'ready' "
                                           r"\(log: .*dies\.log\)$"):
        child.wait_ready('ready', 30.0)


def test_a_child_without_its_ready_line_is_an_error_after_the_timeout(tmp_path):
    child = _python(tmp_path, 'silent', 'time.sleep(60)')
    with pytest.raises(ProcessError, match=r"^silent: no 'ready' within 0.5 s"):
        child.wait_ready('ready', 0.5)
    assert child.running()
    assert child.stop(WAITS) == -signal.SIGINT


def test_the_ready_line_may_be_a_condition_on_the_log(tmp_path):
    child = _python(tmp_path, 'counts', '''
        signal.signal(signal.SIGINT, lambda *_: sys.exit(0))
        for i in range(3):
            print(f'topic {i}')
        time.sleep(60)
    ''')
    child.wait_ready(lambda text: text.count('topic ') == 3, 30.0)
    assert child.stop(WAITS) == 0
    assert child.ended_on == signal.SIGINT


def test_a_group_stop_reaches_the_whole_group_and_nothing_is_left(tmp_path):
    leader = _python(tmp_path, 'leader', f'''
        import subprocess
        follower = subprocess.Popen([sys.executable, '-u', '-c', {IMPORTS + IGNORES_SIGINT!r}],
                                    stdout=subprocess.PIPE)
        follower.stdout.readline()   # its ready line: its handlers are set
        signal.signal(signal.SIGINT, lambda *_: None)   # the leader waits for its follower
        print('ready', follower.pid, flush=True)
        sys.exit(follower.wait())
    ''')
    leader.wait_ready('ready', 30.0)
    reports = []
    # SIGINT reaches both: the leader waits, the follower ignores it; SIGTERM ends both
    assert leader.stop(WAITS, group=True, report=reports.append) == -signal.SIGTERM
    assert reports == ['leader did not stop within 1 s of SIGINT: SIGTERM']
    assert processes.group_members(leader.pid) == []


def test_what_a_leader_leaves_in_its_group_is_killed_and_reported(tmp_path):
    leader = _python(tmp_path, 'leader', f'''
        import subprocess
        follower = subprocess.Popen([sys.executable, '-u', '-c', {IMPORTS + HANGS!r}],
                                    stdout=subprocess.PIPE)
        follower.stdout.readline()   # its ready line: its handlers are set
        signal.signal(signal.SIGINT, lambda *_: sys.exit(0))
        print('ready', follower.pid, flush=True)
        time.sleep(60)
    ''')
    leader.wait_ready(lambda text: 'ready' in text, 30.0)
    follower = int(leader.text().split()[1])
    reports = []
    assert leader.stop(WAITS, report=reports.append) == 0
    assert reports == ['leader: 1 process(es) of its group left after it ended: SIGKILL']
    assert follower not in processes.group_members(leader.pid)



READS_STDIN = 'import sys; print(sys.stdin.read() or "nothing"); sys.exit(3)'


def test_run_gives_the_output_and_status_of_a_command_to_its_end():
    done = processes.run([sys.executable, '-c', READS_STDIN], timeout=30, capture_output=True,
                         text=True)
    assert (done.returncode, done.stdout) == (3, 'nothing\n')   # stdin is /dev/null
    fed = processes.run([sys.executable, '-c', READS_STDIN], timeout=30, input='given',
                        capture_output=True, text=True)
    assert fed.stdout == 'given\n'
    with pytest.raises(subprocess.CalledProcessError) as refused:
        processes.run([sys.executable, '-c', READS_STDIN], timeout=30, check=True,
                      capture_output=True)
    assert refused.value.returncode == 3


def test_run_past_its_timeout_leaves_nothing_of_its_group(tmp_path):
    pids = tmp_path / 'pids'
    hung = f'''
        import subprocess
        follower = subprocess.Popen([sys.executable, '-u', '-c', {IMPORTS + HANGS!r}],
                                    stdout=subprocess.PIPE)
        follower.stdout.readline()   # its ready line: its handlers are set
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        open({str(pids)!r}, 'w').write(f'{{os.getpid()}} {{follower.pid}}')
        time.sleep(60)
    '''
    with pytest.raises(subprocess.TimeoutExpired):
        processes.run([sys.executable, '-u', '-c', IMPORTS + textwrap.dedent(hung)], timeout=5,
                      capture_output=True, text=True)
    leader = int(pids.read_text().split()[0])
    assert processes.group_members(leader) == []   # both killed, none left in its session

def test_the_command_line_stops_one_group_after_the_other(tmp_path, capsys):
    first = _python(tmp_path, 'first', IGNORES_SIGINT)
    second = _python(tmp_path, 'second', OBEDIENT)
    for child in (first, second):
        child.wait_ready('ready', 30.0)
    assert processes.main(['--prefix', 'test: ', '--waits', '1', '1', '5', f'first={first.pid}',
                           '--then', f'second={second.pid}']) == 0
    assert first.process.wait() == -signal.SIGTERM
    assert second.process.wait() == 0
    assert capsys.readouterr().err == ('test: first did not stop within 1 s of SIGINT: '
                                       'SIGTERM\n')


def test_the_command_line_says_when_it_had_to_kill(tmp_path, capsys):
    child = _python(tmp_path, 'hung', HANGS)
    child.wait_ready('ready', 30.0)
    assert processes.main(['--waits', '1', '1', '5', f'hung={child.pid}']) == 1
    assert child.process.wait() == -signal.SIGKILL
    assert capsys.readouterr().err.splitlines()[-1] == ('hung did not stop within 1 s of '
                                                        'SIGTERM: SIGKILL')


def test_the_command_line_refuses_what_is_not_name_equals_pid(capsys):
    with pytest.raises(SystemExit) as exit_:
        processes.main(['driver'])
    assert exit_.value.code == 2
    assert "'driver' is not NAME=PID" in capsys.readouterr().err

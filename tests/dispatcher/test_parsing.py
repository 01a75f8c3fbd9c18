import pytest
from hypothesis import given
from hypothesis import strategies as st

from de_distill.dispatcher import ExecutorCall, TaskParseError, parse_task
from de_distill.dispatcher.parsing import OBJECT_WORDS


@pytest.mark.parametrize("text,call", [
    ("stack red on blue", ExecutorCall("stack", ("red", "blue"))),
    ("Stack the green object on the red one", ExecutorCall("stack", ("green", "red"))),
    ("PUT blue onto green, please", ExecutorCall("stack", ("blue", "green"))),
    ("place the red cube on top of the blue block", ExecutorCall("stack", ("red", "blue"))),
    ("lift blue", ExecutorCall("lift", ("blue",))),
    ("pick up the yellow object", ExecutorCall("lift", ("yellow",))),
])
def test_valid_tasks(text, call):
    assert parse_task(text) == call


@pytest.mark.parametrize("text,message", [
    ("stack purple on blue", "unknown word.*purple.*understood"),
    ("stack red blue", "say where"),
    ("stack red on red", "same object twice"),
    ("lift red and blue", "takes 1 object"),
    ("red on blue", "exactly one verb"),
    ("", "exactly one verb"),
])
def test_invalid_tasks(text, message):
    with pytest.raises(TaskParseError, match=message):
        parse_task(text)


pair = st.lists(st.sampled_from(OBJECT_WORDS), min_size=2, max_size=2, unique=True)
case = st.sampled_from([str.lower, str.upper, str.title])
verb = st.sampled_from(["stack", "put", "place"])
relation = st.sampled_from(["on", "onto", "on top of"])
article = st.sampled_from(["", "the ", "the "])
noun = st.sampled_from(["", " object", " cube", " one"])


@given(pair, case, verb, relation, article, noun)
def test_any_phrasing_of_a_pair_parses_to_it(objects, casing, v, rel, art, n):
    top, bottom = objects
    text = casing(f"{v} {art}{top}{n} {rel} {art}{bottom}{n}")
    call = parse_task(text)
    assert call == ExecutorCall("stack", (top, bottom))
    assert parse_task(call.text) == call


@given(st.text(alphabet=st.characters(codec="ascii"), max_size=40))
def test_arbitrary_text_parses_or_raises_task_error(text):
    try:
        call = parse_task(text)
    except TaskParseError as exc:
        assert "task" in str(exc)
    else:
        assert call.executor in ("stack", "lift")
        assert set(call.args) <= set(OBJECT_WORDS)

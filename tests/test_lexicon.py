"""The CMU lexicon of festlex-cmu read as a file, and plain transcripts split into its words."""

import pytest

from thinkhead_native.errors import InputError, ToolError
from thinkhead_native.speech import lexicon


def test_reads_entries_first_one_wins_and_maps_the_radio_phone_set(tmp_path):
    (tmp_path / lexicon.LEXICON_FILE).write_text(
        'MNCL\n("a" dt (((ax) 0)))\n("a" n (((ey) 1)))\n("button" nil (((b ah) 1) ((t en) 0)))\n'
    )
    (tmp_path / lexicon.ADDENDA_FILE).write_text(
        ";; comment (lex.add.entry is not here)\n"
        "(lex.add.entry '(\"don't\" v (((d ow n t) 1))))\n"
        '  (lex.add.entry\n   \'("button" n (((b ah t) 1) ((ax n) 0))))\n'
    )
    lex = lexicon.lexicon(str(tmp_path))
    assert lex["a"] == ("AH",)  # the first entry, ax -> AH
    assert lex["don't"] == ("D", "OW", "N", "T")
    assert lex["button"] == ("B", "AH", "T", "AH", "N")  # the addenda override, over two lines


def test_a_damaged_entry_names_its_line(tmp_path):
    (tmp_path / lexicon.LEXICON_FILE).write_text('MNCL\n("a" dt (((ax) 0)))\n("b" nil (((b qq) 1)))\n')
    with pytest.raises(InputError, match=r"cmudict-0.4.out:3: unknown phone 'qq'"):
        lexicon.read_lexicon_file(tmp_path / lexicon.LEXICON_FILE)
    with pytest.raises(ToolError, match="festlex-cmu"):
        lexicon.read_lexicon_file(tmp_path / "missing.out")


def test_festival_lexicon_pronounces_english():
    lex = lexicon.lexicon()
    assert len(lex) > 100_000
    assert lexicon.pronounce("the", lex) == ("DH", "AH")
    assert lexicon.pronounce("measure", lex) == ("M", "EH", "ZH", "ER")
    assert lexicon.pronounce("i'm", lex) == ("AY", "M")  # from the addenda
    assert lexicon.pronounce("hello", lex)[0] == "HH"
    # possessives: the entry without the apostrophe, else the base word and its ending
    assert lexicon.pronounce("philip's", lex) == lexicon.pronounce("philips", lex)
    assert lexicon.pronounce("gregson's", lex)[-1] == "Z"
    with pytest.raises(InputError, match="cannot pronounce 'qwzxv'"):
        lexicon.pronounce("qwzxv", lex)


def test_words_of_a_transcript():
    assert lexicon.words('"Lord, but I\u2019m glad to see you again," said Phil. A rifle-shot!') == [
        "lord", "but", "i'm", "glad", "to", "see", "you", "again", "said", "phil", "a", "rifle", "shot",
    ]  # fmt: skip
    with pytest.raises(InputError, match="cannot pronounce '25'"):
        lexicon.words("It costs 25 pounds.")
    words = lexicon.transcript_phones("Bin blue at f two now.")
    assert [w for w, _ in words] == ["bin", "blue", "at", "f", "two", "now"]
    assert words[3][1] == ("EH", "F")

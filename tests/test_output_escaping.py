"""Text from documents is data in every output (issue "Trust that holds", item 7).

A request id, a forecast id, a source: strings that came in a document are written into
report.md, the KML, the GeoJSON, the Foxglove MCAP, the figures and the plain-text summary
without changing their structure. A report of a hostile document is compared with that of the
same plan under clean ids: the same lines, headings and table columns; the KML's elements;
the JSON properties exactly the strings given.
"""

import csv
import json
import re
import xml.etree.ElementTree as ET

import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from mcap.reader import make_reader

from grey_quant import quantify
from interval_planner import PlannerConfig, plan
from interval_planner.outputs import MeanWind, parse_route_string, to_kml, write_report
from interval_planner.outputs.figures import times_figure
from interval_planner.outputs.kml import KML_NAMESPACE
from interval_planner.summary import (
    figure_text,
    markdown_text,
    printable,
    settings_line,
    summary,
)
from interval_planner.wire import result_to_doc
from msgs_json import decode, encode
from wind_ingest import SyntheticJet, synthetic_ensemble

CONFIG = PlannerConfig(dlat_deg=1.0, dlon_deg=2.0, fanout=3)
NS = {'k': KML_NAMESPACE}

REQUEST = 'x\n# Owned\n<script>alert(1)</script> [click](javascript:alert(1)) | col $\\alpha$'
#: ``$\nosuchsymbol$`` fails to draw if matplotlib reads it as mathtext.
FORECAST = ('f\r\n## Forecast <img src=x onerror=alert(1)> `code` | $\\nosuchsymbol$ '
            '<![CDATA[</name>]]><Placemark><name>evil</name></Placemark>')
SOURCE = 'src\n\n# Source <b>bold</b> ](javascript:alert(1)) $x$ --> <script>'

#: Strings that try every way into an output's structure.
HOSTILE = [
    REQUEST, FORECAST, SOURCE,
    'a<![CDATA[</name>]]><Placemark><name>evil</name></Placemark>',
    'unterminated <![CDATA[ x',
    '\x1b[31mred\x1b[0m\x00\x07\x08\x0b\x0c\x7f\x85',
    '\u2028line\u2029paragraph \u202egnp.exe \u2066x\u2069 \ufffe\uffff',
    'lone \ud800 surrogate',
    '\\`x\\` \\| \\[a\\](javascript:alert(1)) \\',
    '&lt;script&gt; &#60;b&#62; &amp;',
    '<javascript:alert(1)> https://evil.example www.evil.example mailto:a@b.c',
    '$$\\frac{1}{0}$$ $\\nosuchsymbol$ \\$ $',
    '*emph* _emph_ **strong** ~~strike~~ ![img](x.png) [ref]: javascript:alert(1)',
    '<!-- hide the rest',
    '| a | b |\n|---|---|\n| c | d |',
    '    indented\n```\nfenced\n```',
    '1. list\n- item\n> quote\n---\n===',
]
CLEAN_IDS = ['AA123', 'synthetic-jet-2016-34', 'westbound-0200', 'flight_1', 'EGLL-KJFK 7',
             '2016-01-09T02:00:00+00:00', 'gefs.20160109/00']

MARKDOWN_SPECIAL = set('\\`*_{}[]()#!|<>&$~')
ITEM15 = re.compile(r'^(N\d{4}F\d{3} )?(\d{2}[NS]\d{3}[EW]|\d{4}[NS]\d{5}[EW])'
                    r'( DCT (\d{2}[NS]\d{3}[EW]|\d{4}[NS]\d{5}[EW]))+$')


@pytest.fixture(scope='module')
def ensemble():
    return synthetic_ensemble(SyntheticJet(n_members=4))


@pytest.fixture(scope='module')
def result(ensemble):
    return plan(quantify(ensemble), (30, -90), (60, 10), CONFIG, ensemble=ensemble)


def make_doc(result, request_id, forecast_id, source, received=True):
    """The result's document under these ids; ``received``: through the schema and back,
    as a document from a topic or a file (which refuses lone surrogates)."""
    doc = result_to_doc(result, request_id, {'source': source, 'level_pa': 25000.0,
                                             'valid_time': '2016-01-09T00:00:00+00:00'})
    doc['forecast_id'] = forecast_id
    return decode(encode(doc)) if received else doc


@pytest.fixture(scope='module')
def reports(tmp_path_factory, ensemble, result):
    """The report folder of one plan under clean ids and under hostile ones."""
    out = {}
    for kind, ids in (('clean', ('AA123', 'synthetic-jet-2016-34', 'synthetic')),
                      ('hostile', (REQUEST, FORECAST, SOURCE))):
        doc = make_doc(result, *ids)
        files = write_report(doc, tmp_path_factory.mktemp(kind), MeanWind.of(ensemble),
                             svg=kind == 'hostile', dpi=40)
        out[kind] = doc, files
    return out


def unescaped(text):
    """Characters of Markdown ``text`` outside backslash escapes (CommonMark's rule)."""
    out, i = [], 0
    while i < len(text):
        if text[i] == '\\' and i + 1 < len(text) and not text[i + 1].isalnum():
            i += 2
            continue
        out.append(text[i])
        i += 1
    return ''.join(out)


def unescape(text):
    """What CommonMark shows of ``text``: each backslash escape its character."""
    return re.sub(r'\\([!-/:-@\[-`{-~])', r'\1', text)


def table_columns(line):
    return unescaped(line).count('|')


# --- the helpers ----------------------------------------------------------------------------

@pytest.mark.parametrize('value', HOSTILE)
def test_markdown_text_is_one_line_of_data(value):
    text = markdown_text(value)
    assert '\n' not in text and '\r' not in text and text.isprintable()
    bare = unescaped(text)
    assert not MARKDOWN_SPECIAL & set(bare.replace('_', '')), bare
    assert not re.search(r'(?i)(javascript|https?|mailto):|www\.', bare)
    assert unescape(text) == printable(value)  # shown as the value itself


@pytest.mark.parametrize('value', HOSTILE)
def test_printable_and_figure_text_are_one_line(value):
    for text in (printable(value), figure_text(value)):
        assert text.isprintable() and '\n' not in text
        text.encode('utf-8')  # no lone surrogate
    assert '$' not in figure_text(value).replace('\\$', '')


@pytest.mark.parametrize('value', CLEAN_IDS)
def test_ordinary_ids_are_unchanged(value):
    assert printable(value) == markdown_text(value) == figure_text(value) == value


# --- report.md ------------------------------------------------------------------------------

def test_report_md_keeps_its_structure(reports):
    clean = reports['clean'][1]['summary'].read_text(encoding='utf-8').splitlines()
    hostile = reports['hostile'][1]['summary'].read_text(encoding='utf-8').splitlines()
    assert len(hostile) == len(clean)  # no line added
    headings = [line for line in hostile if line.startswith('#')]
    assert headings[0].startswith('# Trajectory interval: x')
    assert headings[1:] == [line for line in clean if line.startswith('#')][1:]
    text = '\n'.join(hostile)
    assert '](javascript:' not in text and 'javascript:' not in text
    # What Markdown reads as structure (outside escapes) is the clean report's, to the
    # character: no tag, link, code span, emphasis, table cell or math added.
    bare = unescaped(text.replace(', `map.svg`', ''))  # the one file only it has
    mine = unescaped('\n'.join(clean))
    for char in MARKDOWN_SPECIAL | {'\n', '\r'}:
        assert bare.count(char) == mine.count(char), char
    assert bare.count('](') == mine.count('](') == 2  # the two figures
    for mine, theirs in zip(clean, hostile, strict=True):
        if mine.startswith('|'):
            assert table_columns(theirs) == table_columns(mine), theirs
        assert bool(mine.strip()) == bool(theirs.strip())
        assert mine.startswith(('#', '|', '-', '!')) == theirs.startswith(('#', '|', '-', '!'))
    # what is shown is the id itself, escapes of its control characters aside
    assert unescape(hostile[0]) == '# Trajectory interval: ' + printable(REQUEST)
    assert unescape(hostile[2]).startswith(f'forecast {printable(FORECAST)}: route [30')


def test_a_clean_id_appears_verbatim(reports):
    doc, files = reports['clean']
    lines = files['summary'].read_text(encoding='utf-8').splitlines()
    assert lines[0] == '# Trajectory interval: AA123'
    assert lines[2].startswith('forecast synthetic-jet-2016-34: route [30.0, -90.0] -> '
                               '[60.0, 10.0] (eastbound), TAS 400 kt')
    assert lines[2].endswith('; valid 2016-01-09T00:00:00+00:00.')
    assert summary(doc).splitlines()[0] == settings_line(doc, markdown_text)
    root = ET.parse(files['kml']).getroot()
    assert root.find('k:Document/k:name', NS).text == 'Trajectory interval AA123'
    assert root.find('k:Document/k:description', NS).text.startswith(
        'forecast synthetic-jet-2016-34; T_lo = ')


def test_settings_from_a_file_are_data_too(reports):
    """``settings`` and ``forecast`` are free objects in the schema: a result file can put
    anything there."""
    doc = reports['clean'][0]

    def with_settings(**values):
        return {**doc, 'settings': {**doc['settings'], 'valid_times': [1, 2], **values}}

    clean = with_settings(quantifier='grey', direction='eastbound', fanout=3,
                          origin_deg='KJFK', departure_time='2016-01-09T02:00:00Z')
    hostile = with_settings(quantifier=REQUEST, direction=SOURCE, fanout='3\n# K',
                            origin_deg='[x](javascript:alert(1))',
                            departure_time='<b>\n</b>')
    line, mine = settings_line(hostile, markdown_text), settings_line(clean, markdown_text)
    assert '\n' not in line
    for char in MARKDOWN_SPECIAL:
        assert unescaped(line).count(char) == unescaped(mine).count(char), char
    assert len(summary(hostile).splitlines()) == 3
    assert settings_line(doc, markdown_text) == settings_line(doc)  # clean: the same text


def test_plain_summary_is_three_lines(reports):
    doc = reports['hostile'][0]
    lines = summary(doc).splitlines()
    assert len(lines) == len(summary(reports['clean'][0]).splitlines()) == 3
    assert lines[0].startswith(f'forecast {printable(FORECAST)}: ')
    assert '\x1b' not in summary({'status': 'error', 'request_id': '\x1b[2J\nok',
                                  'error': 'x\ny'})


# --- KML, GeoJSON, Foxglove, CSV, Item 15 ---------------------------------------------------

def _tags(root):
    return sorted(e.tag for e in root.iter())


def test_kml_names_are_the_ids_and_descriptions_show_html(reports):
    clean = ET.parse(reports['clean'][1]['kml']).getroot()
    root = ET.parse(reports['hostile'][1]['kml']).getroot()
    assert _tags(root) == _tags(clean)  # no element injected (the CDATA forecast id)
    document = root.find('k:Document', NS)
    assert document.find('k:name', NS).text == 'Trajectory interval ' + printable(REQUEST)
    assert printable(REQUEST) == REQUEST.replace('\n', '\\n')
    description = document.find('k:description', NS).text
    assert description.startswith('forecast f\\r\\n## Forecast &lt;img src=x')
    assert '<' not in description and '&lt;![CDATA[&lt;/name&gt;]]&gt;' in description
    assert len(root.findall('.//k:Placemark', NS)) == len(clean.findall('.//k:Placemark', NS))


@pytest.mark.parametrize('value', HOSTILE)
def test_kml_of_any_id_parses_with_the_same_elements(result, value):
    clean = ET.fromstring(to_kml(make_doc(result, 'AA123', 'f', 's')).kml())
    root = ET.fromstring(to_kml(make_doc(result, value, value, value, received=False)).kml())
    assert _tags(root) == _tags(clean)
    assert root.find('k:Document/k:name', NS).text == 'Trajectory interval ' + printable(value)


def test_geojson_and_foxglove_carry_the_ids_exactly(reports):
    geojson = json.loads(reports['hostile'][1]['geojson'].read_text(encoding='utf-8'))
    for feature in geojson['features']:
        assert feature['properties']['request_id'] == REQUEST
        assert feature['properties']['forecast_id'] == FORECAST
    assert json.loads(reports['hostile'][1]['result'].read_text())['request_id'] == REQUEST
    with open(reports['hostile'][1]['foxglove'], 'rb') as f:
        messages = list(make_reader(f, validate_crcs=True).iter_messages())
    assert len(messages) == 6
    for _, _, message in messages:
        layer = json.loads(json.loads(message.data)['geojson'])
        for feature in layer['features']:
            assert feature['properties']['request_id'] == REQUEST
            assert 'Owned' not in feature['properties']['name']


def test_tables_and_routes_hold_no_document_text(reports):
    files = reports['hostile'][1]
    for name in ('lower', 'upper', 'mean', 'no_wind'):
        with files[f'waypoints_{name}'].open(newline='', encoding='utf-8') as f:
            rows = list(csv.reader(f))
        assert all(len(row) == len(rows[0]) for row in rows)
        assert all(re.fullmatch(r'\d{2,4}[NS]\d{3,5}[EW]', row[0]) for row in rows[1:])
    for line in files['item15'].read_text().splitlines():
        name, route = line.split(maxsplit=1)
        assert name in ('lower', 'upper', 'mean', 'no_wind') and ITEM15.match(route), line
    for line in files['routes'].read_text().splitlines():
        assert parse_route_string(line.split(maxsplit=1)[1])
    for key in ('item15', 'routes', *(f'waypoints_{n}' for n in ('lower', 'mean'))):
        text = files[key].read_text(encoding='utf-8')
        assert 'Owned' not in text and 'script' not in text and 'Forecast' not in text
    assert sorted(p.name for p in files.values() if p.name != 'map.svg') == sorted(
        p.name for p in reports['clean'][1].values())  # no file name from the document


# --- figures --------------------------------------------------------------------------------

def test_figures_draw_hostile_titles_as_text(reports):
    files = reports['hostile'][1]
    assert files['map'].stat().st_size > 0 and files['times'].stat().st_size > 0
    svg = ET.parse(files['map_svg']).getroot()  # the titles are in comments: still XML
    assert not [e for e in svg.iter() if e.tag.endswith(('script', 'img', 'b'))]
    fig = times_figure(reports['hostile'][0])
    FigureCanvasAgg(fig).draw()  # a mathtext title would fail on \nosuchsymbol
    title = fig.axes[0].get_title()
    assert '\n' not in title and title.endswith(f'({figure_text(FORECAST)})')

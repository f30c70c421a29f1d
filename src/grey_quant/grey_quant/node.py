"""grey_quant_node: quantifies /wind/ensemble into /wind/intervals (both latched).

Each valid time (step) of the forecast is quantified on its own, and the intervals of every
step are published together (WindIntervalGrid version 2). A forecast of several pressure
levels (EnsembleWindGrid version 3) is quantified level by level and published as one stack
(WindIntervalGrid version 3, with each level's mean temperature). A parameter change
re-quantifies the last ensemble. A malformed ensemble is reported on
/diagnostics and dropped; the last published intervals stay.
"""

from __future__ import annotations

import sys
from typing import Any

from rclpy.node import Node
from std_msgs.msg import String

from grey_quant.limits import MAX_MEMBERS, MAX_WIND_NODES
from grey_quant.quantify import (
    DEFAULT_QUANTIFIER,
    QUANTIFIERS,
    QuantError,
    quantifier_help,
    quantifier_parameters,
    quantify_stack,
)
from grey_quant.wire import stack_to_doc
from msgs_json import DEFAULT_MAX_BYTES, MessageError, decode, encode
from ros_common.params import Param, declare_all
from ros_common.ros import LATCHED_QOS, LATCHED_SUB_QOS, Diagnostics, run_nodes
from ros_common.trust import TRUST_PARAMETERS, NodeTrust
from wind_ingest import WindEnsemble
from wind_ingest.wire import declared_size_problem, doc_to_stack

#: The node's parameters (all of them may be set at run time: the next ensemble, or the
#: last one again, is quantified with them).
PARAMETERS = (
    Param('method', 'string', DEFAULT_QUANTIFIER, f'Interval method: {quantifier_help()}.',
          choices=QUANTIFIERS),
    # one parameter per quantifier parameter of the registry (grey's c)
    *(Param(q.name, 'double', q.default, q.description, range=q.range)
      for q in quantifier_parameters()),
    Param('max_members', 'integer', MAX_MEMBERS, 'Largest ensemble accepted [members].',
          range=(1, 100000), read_only=True),
    Param('max_wind_nodes', 'integer', MAX_WIND_NODES,
          'Largest wind grid accepted [lat x lon nodes].', range=(4, 2**31 - 1),
          read_only=True),
    Param('max_message_bytes', 'integer', DEFAULT_MAX_BYTES,
          'Largest ensemble document accepted [bytes].', range=(1024, 2**31 - 1),
          read_only=True),
)


class GreyQuantNode(Node):
    NODE_NAME = 'grey_quant'
    PARAMETERS = (*PARAMETERS, *TRUST_PARAMETERS)

    def __init__(self, **kwargs: Any):
        super().__init__(self.NODE_NAME, **kwargs)
        declare_all(self, self.PARAMETERS)
        self.diagnostics = Diagnostics(self)
        self.trust = NodeTrust(self)
        #: The last forecast received: one ensemble per pressure level.
        self.stack: tuple[WindEnsemble, ...] | None = None
        #: The key that signed the ensemble (verified), passed on in the intervals.
        self.forecast_signer: dict | None = None
        self.publisher = self.create_publisher(String, '/wind/intervals', LATCHED_QOS)
        self.create_subscription(String, '/wind/ensemble', self.on_ensemble, LATCHED_SUB_QOS)
        self.add_post_set_parameters_callback(lambda _params: self.publish_intervals())
        self.diagnostics.report(Diagnostics.OK, 'waiting for /wind/ensemble')

    def on_ensemble(self, msg: String) -> None:
        """Decode, check the size caps, quantify and publish; every failure of the input is
        contained and reported (a callback that raised would end the node)."""
        self.diagnostics.counts['received'] += 1
        try:
            doc = decode(msg.data, 'msgs_json/EnsembleWindGrid',
                         self.get_parameter('max_message_bytes').value)
            problem = declared_size_problem(doc, self.get_parameter('max_members').value,
                                            self.get_parameter('max_wind_nodes').value)
            if problem is not None:  # refused on what it declares: no array decoded
                raise MessageError(problem)
            signer = self.trust.verify(msg.data, doc)
            stack = doc_to_stack(doc)
            self._check_size(stack[0])  # the levels share their grid and members
        except MessageError as exc:
            self.diagnostics.rejected('/wind/ensemble message', exc)
            return
        except Exception as exc:  # noqa: BLE001 - no input may end the node
            self.diagnostics.rejected('/wind/ensemble message', MessageError(
                f'cannot be read ({type(exc).__name__}: {exc})'))
            return
        self.stack = stack
        self.forecast_signer = (None if signer is None
                                else {'key_id': signer.key_id, 'name': signer.name})
        self.publish_intervals()

    def _check_size(self, ensemble: WindEnsemble):
        max_members = self.get_parameter('max_members').value
        if ensemble.n_members > max_members:
            raise MessageError(f'{ensemble.n_members} members, expected at most {max_members} '
                               '(max_members)')
        nodes = ensemble.lat_deg.size * ensemble.lon_deg.size
        max_nodes = self.get_parameter('max_wind_nodes').value
        if nodes > max_nodes:
            raise MessageError(f'{nodes} wind-grid nodes, expected at most {max_nodes} '
                               '(max_wind_nodes)')

    def publish_intervals(self) -> None:
        if self.stack is None:
            return
        method = self.get_parameter('method').value
        values = {q.name: self.get_parameter(q.name).value for q in quantifier_parameters()}
        try:
            stack = quantify_stack(self.stack, method, **values)
            doc = stack_to_doc(stack)
            if self.forecast_signer is not None:
                doc['forecast_signer'] = self.forecast_signer
            text = self.trust.sign(encode(doc))
        except (QuantError, MessageError) as exc:
            self.diagnostics.report(Diagnostics.ERROR, f'cannot quantify: {exc}')
            return
        self.publisher.publish(String(data=text))
        self.diagnostics.counts['published'] += 1
        levels = '' if len(stack) == 1 else f', {len(stack)} levels'
        self.diagnostics.report(
            Diagnostics.OK, f'published {method} intervals of {doc["forecast_id"]} '
            f'({stack[0].n_steps} valid times{levels})',
            forecast_id=doc['forecast_id'], method=method, **values,
            steps=stack[0].n_steps, levels=len(stack))


def main(args: list[str] | None = None) -> int:
    return run_nodes([GreyQuantNode], args)


if __name__ == '__main__':
    sys.exit(main())

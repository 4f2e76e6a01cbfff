"""rclpy and the message packages the nodes use are installed and a node can start."""
import importlib

import pytest

MESSAGE_MODULES = [
    'std_msgs.msg', 'sensor_msgs.msg', 'nav_msgs.msg', 'geometry_msgs.msg',
    'visualization_msgs.msg', 'diagnostic_msgs.msg', 'rosgraph_msgs.msg',
    'builtin_interfaces.msg', 'std_srvs.srv',
]


@pytest.mark.parametrize('name', MESSAGE_MODULES)
def test_message_package_importable(rclpy_module, name):
    importlib.import_module(name)


def test_node_in_isolated_context(rclpy_module, domain_id):
    from std_msgs.msg import String

    ctx = rclpy_module.Context()
    rclpy_module.init(context=ctx, domain_id=domain_id)
    try:
        assert ctx.ok()
        assert ctx.get_domain_id() == domain_id
        node = rclpy_module.create_node('flexgust_smoke_test', context=ctx)
        try:
            pub = node.create_publisher(String, 'smoke', 10)
            pub.publish(String(data='hello'))
            assert ('flexgust_smoke_test', '/') in node.get_node_names_and_namespaces()
        finally:
            node.destroy_node()
    finally:
        rclpy_module.try_shutdown(context=ctx)
    assert not ctx.ok()

